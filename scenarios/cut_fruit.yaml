version: 1
name: cut_fruit
description: Cut the apple with the knife.
seed: 0
scene:
  camera: {position: [0.2, -0.7, 0.5], look_at: [0.5, 0.0, 0.05]}
  objects:
    - {id: knife, type: knife, color: black, position: [0.42, -0.18, 0.0], yaw_deg: 90}
    - {id: apple, type: fruit, shape: apple, color: red, position: [0.55, 0.1, 0.0]}
  randomize: {position_jitter_m: 0.03, yaw_jitter_deg: 15}
instruction: Cut the apple with the knife.
steps:
  - {op: cut, tool: knife, target: apple}
success:
  - {predicate: cut, what: apple}
limits: {time_s: 60}
