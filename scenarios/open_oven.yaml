version: 1
name: open_oven
description: Open the oven door by its handle (bottom-hinged door, folds down toward the robot).
seed: 0
scene:
  camera: {position: [0.2, -0.85, 0.6], look_at: [0.55, 0.0, 0.12]}
  objects:
    - id: oven
      type: oven
      color: gray
      position: [0.78, 0.0, 0.0]
      joint: {start: 0.0}
    - id: cup
      type: cup
      color: red
      position: [0.42, 0.3, 0.0]
  randomize:
    position_jitter_m: 0.02
    yaw_jitter_deg: 20
instruction: Open the oven.
steps:
  - {op: open, target: oven}
success:
  - {predicate: joint_fraction, what: oven, at_least: 0.6}
limits:
  time_s: 40
