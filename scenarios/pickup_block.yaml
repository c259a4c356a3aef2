version: 1
name: pickup_block
description: Pick up the yellow block.
seed: 0
scene:
  objects:
    - {id: block, type: block, color: yellow, position: [0.5, 0.1, 0.0], size: {x: 0.05, y: 0.04, z: 0.05}}
    - {id: cup, type: cup, position: [0.5, -0.15, 0.0]}
  randomize: {position_jitter_m: 0.04, yaw_jitter_deg: 45}
instruction: Pick up the yellow block.
steps:
  - {op: pickup, target: block}
success:
  - {predicate: lifted, what: block, min_height_m: 0.1}
  - {predicate: held, what: block}
limits: {time_s: 30}
