version: 1
name: pickup_cup
description: Pick the red cup up off the table.
seed: 0
scene:
  objects:
    - id: cup
      type: cup
      color: red
      position: [0.52, -0.10, 0.0]
    - id: plate
      type: plate
      color: white
      position: [0.55, 0.15, 0.0]
  randomize:
    position_jitter_m: 0.03
    yaw_jitter_deg: 30
instruction: Pick up the red cup.
steps:
  - {op: grasp, target: cup}
  - {op: pickup, target: cup}
success:
  - {predicate: lifted, what: cup, min_height_m: 0.1}
  - {predicate: held, what: cup}
  - {predicate: upright, what: cup, max_tilt_deg: 20}
limits:
  time_s: 30
