version: 1
name: pickup_block_depth_dropout
description: Pick up the red block while 40 % of the depth pixels drop out for the first 6 s (fault injection).
seed: 0
scene:
  objects:
    - {id: block, type: block, color: red, position: [0.5, 0.0, 0.0]}
    - {id: bowl, type: bowl, color: yellow, position: [0.55, 0.22, 0.0]}
  randomize: {position_jitter_m: 0.04, yaw_jitter_deg: 45}
instruction: Pick up the red block.
steps:
  - {op: pickup, target: block}
success:
  - {predicate: lifted, what: block, min_height_m: 0.1}
faults:
  - {type: depth_dropout, from_s: 0.0, to_s: 6.0, fraction: 0.4}
limits:
  time_s: 40
