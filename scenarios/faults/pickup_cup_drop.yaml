version: 1
name: pickup_cup_drop
description: Pick the red cup up; it slips out of the hand during the lift (fault injection).
seed: 0
scene:
  objects:
    - {id: cup, type: cup, color: red, position: [0.52, -0.10, 0.0]}
    - {id: plate, type: plate, color: white, position: [0.55, 0.15, 0.0]}
  randomize: {position_jitter_m: 0.03, yaw_jitter_deg: 30}
instruction: Pick up the red cup.
steps:
  - {op: grasp, target: cup}
  - {op: pickup, target: cup}
success:
  - {predicate: lifted, what: cup, min_height_m: 0.1}
  - {predicate: held, what: cup}
faults:
  - {type: drop, at_s: 3.9}
limits:
  time_s: 40
