version: 1
name: cut_orange
description: Cut the (small) orange with the knife.
seed: 0
scene:
  camera: {position: [0.2, -0.7, 0.5], look_at: [0.5, 0.0, 0.05]}
  objects:
    - {id: knife, type: knife, position: [0.4, 0.2, 0.0], yaw_deg: -90}
    - {id: orange, type: fruit, shape: orange, color: orange, position: [0.55, -0.1, 0.0], size: {radius: 0.033}}
  randomize: {position_jitter_m: 0.03}
instruction: Cut the orange.
steps:
  - {op: cut, tool: knife, target: orange}
success:
  - {predicate: cut, what: orange}
limits: {time_s: 60}
