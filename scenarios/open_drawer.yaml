version: 1
name: open_drawer
description: Open the drawer by its handle.
seed: 0
scene:
  camera: {position: [0.15, -0.8, 0.6], look_at: [0.55, 0.0, 0.1]}
  objects:
    - {id: drawer, type: drawer, color: brown, position: [0.72, 0.0, 0.0]}
    - {id: cup, type: cup, color: blue, position: [0.4, 0.28, 0.0]}
  randomize: {position_jitter_m: 0.02, yaw_jitter_deg: 20}
instruction: Open the drawer.
steps:
  - {op: open, target: drawer}
success:
  - {predicate: joint_fraction, what: drawer, at_least: 0.6}
limits: {time_s: 40}
