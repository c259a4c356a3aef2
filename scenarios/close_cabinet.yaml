version: 1
name: close_cabinet
description: Close the open cabinet door by its handle (side-hinged, swings shut away from the robot).
seed: 0
scene:
  camera: {position: [0.15, -0.85, 0.7], look_at: [0.55, 0.0, 0.15]}
  objects:
    - {id: cabinet, type: cabinet, color: brown, position: [0.78, -0.2, 0.0], joint: {start: 0.6}}
    - {id: block, type: block, color: green, position: [0.45, 0.25, 0.0]}
  randomize: {position_jitter_m: 0.02, yaw_jitter_deg: 20}
instruction: Close the cabinet.
steps:
  - {op: close, target: cabinet}
success:
  - {predicate: joint_fraction, what: cabinet, at_most: 0.1}
limits: {time_s: 40}
