version: 1
name: pickup_mug
description: Pick up the blue mug by its rim.
seed: 0
scene:
  objects:
    - {id: mug, type: mug, color: blue, position: [0.5, 0.0, 0.0]}
  randomize: {position_jitter_m: 0.04, yaw_jitter_deg: 90}
instruction: Pick up the blue mug.
steps:
  - {op: pickup, target: mug}
success:
  - {predicate: lifted, what: mug, min_height_m: 0.1}
  - {predicate: held, what: mug}
limits: {time_s: 30}
