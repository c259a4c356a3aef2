version: 1
name: pull_drawer
description: Pull the (wider, white) drawer out by 12 cm.
seed: 0
scene:
  camera: {position: [0.15, -0.8, 0.6], look_at: [0.55, 0.0, 0.1]}
  objects:
    - {id: drawer, type: drawer, color: white, position: [0.74, -0.05, 0.0], size: {y: 0.42, z: 0.16}}
instruction: Pull the drawer out.
steps:
  - {op: pull, target: drawer, params: {distance_m: 0.12}}
success:
  - {predicate: joint_fraction, what: drawer, at_least: 0.5}
limits: {time_s: 40}
