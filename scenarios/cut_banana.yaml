version: 1
name: cut_banana
description: Cut the banana in two with the knife.
seed: 0
scene:
  camera: {position: [0.2, -0.7, 0.5], look_at: [0.5, 0.0, 0.05]}
  objects:
    - {id: knife, type: knife, color: brown, position: [0.42, -0.18, 0.0], yaw_deg: 90}
    - {id: banana, type: fruit, shape: banana, color: yellow, position: [0.55, 0.12, 0.0], size: {radius: 0.035}}
  randomize: {position_jitter_m: 0.03, yaw_jitter_deg: 40}
instruction: Cut the banana.
steps:
  - {op: cut, tool: knife, target: banana}
success:
  - {predicate: cut, what: banana}
limits: {time_s: 60}
