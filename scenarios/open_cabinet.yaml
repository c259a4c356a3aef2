version: 1
name: open_cabinet
description: Open the (taller, white) cabinet door by its handle.
seed: 0
scene:
  camera: {position: [0.15, -0.85, 0.7], look_at: [0.55, 0.0, 0.15]}
  objects:
    - {id: cabinet, type: cabinet, color: white, position: [0.8, 0.05, 0.0], size: {z: 0.45}}
  randomize: {position_jitter_m: 0.02}
instruction: Open the cabinet.
steps:
  - {op: open, target: cabinet, params: {fraction: 0.6}}
success:
  - {predicate: joint_fraction, what: cabinet, at_least: 0.5}
limits: {time_s: 40}
