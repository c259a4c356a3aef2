version: 1
name: close_drawer
description: Push the open drawer shut by its handle.
seed: 0
scene:
  camera: {position: [0.15, -0.8, 0.6], look_at: [0.55, 0.0, 0.1]}
  objects:
    - {id: drawer, type: drawer, color: gray, position: [0.72, 0.08, 0.0], joint: {start: 0.8}}
instruction: Close the drawer.
steps:
  - {op: close, target: drawer}
success:
  - {predicate: joint_fraction, what: drawer, at_most: 0.1}
limits: {time_s: 40}
