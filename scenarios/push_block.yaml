version: 1
name: push_block
description: Push the red block 10 cm away from the robot.
seed: 0
scene:
  objects:
    - {id: block, type: block, color: red, position: [0.45, 0.0, 0.0]}
    - {id: plate, type: plate, position: [0.5, 0.25, 0.0]}
  randomize: {position_jitter_m: 0.04, yaw_jitter_deg: 30}
instruction: Push the red block away.
steps:
  - {op: push, target: block, params: {distance_m: 0.1, direction: away_from_robot}}
success:
  - {predicate: moved, what: block, direction: away_from_robot, min_distance_m: 0.07}
  - {predicate: upright, what: block, max_tilt_deg: 15}
limits: {time_s: 30}
