version: 1
name: place_block_in_bowl
description: Put the green block into the bowl.
seed: 0
scene:
  objects:
    - {id: block, type: block, color: green, position: [0.45, -0.15, 0.0]}
    - {id: bowl, type: bowl, color: white, position: [0.55, 0.15, 0.0]}
  randomize: {position_jitter_m: 0.03, yaw_jitter_deg: 30}
instruction: Put the green block in the bowl.
steps:
  - {op: pickup, target: block}
  - {op: place, tool: block, target: bowl}
success:
  - {predicate: inside, what: block, container: bowl}
limits: {time_s: 60}
