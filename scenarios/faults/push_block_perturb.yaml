version: 1
name: push_block_perturb
description: Push the red block away; someone nudges it 4 cm sideways before the stroke (fault injection).
seed: 0
scene:
  objects:
    - {id: block, type: block, color: red, position: [0.45, 0.0, 0.0]}
  randomize: {position_jitter_m: 0.03, yaw_jitter_deg: 20}
instruction: Push the red block away.
steps:
  - {op: push, target: block, params: {distance_m: 0.1, direction: away_from_robot}}
success:
  - {predicate: moved, what: block, direction: away_from_robot, min_distance_m: 0.07}
faults:
  - {type: perturb, what: block, at_s: 1.0, offset: [0.0, 0.04, 0.0]}
limits:
  time_s: 40
