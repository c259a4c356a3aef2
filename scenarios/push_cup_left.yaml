version: 1
name: push_cup_left
description: Push the green cup 8 cm to the left.
seed: 0
scene:
  objects:
    - {id: cup, type: cup, color: green, position: [0.5, -0.1, 0.0]}
  randomize: {position_jitter_m: 0.04}
instruction: Push the green cup to the left.
steps:
  - {op: push, target: cup, params: {distance_m: 0.08, direction: left}}
success:
  - {predicate: moved, what: cup, direction: left, min_distance_m: 0.05}
  - {predicate: upright, what: cup, max_tilt_deg: 15}
limits: {time_s: 30}
