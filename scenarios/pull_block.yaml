version: 1
name: pull_block
description: Pull the blue block 10 cm toward the robot.
seed: 0
scene:
  objects:
    - {id: block, type: block, color: blue, position: [0.6, 0.05, 0.0], size: {x: 0.04, y: 0.05, z: 0.05}}
  randomize: {position_jitter_m: 0.04, yaw_jitter_deg: 30}
instruction: Pull the blue block toward you.
steps:
  - {op: pull, target: block, params: {distance_m: 0.1}}
success:
  - {predicate: moved, what: block, direction: toward_robot, min_distance_m: 0.07}
limits: {time_s: 30}
