version: 1
name: place_cup_drop
description: Put the red cup on the plate; it slips out of the hand while being carried (fault injection).
seed: 0
scene:
  objects:
    - {id: cup, type: cup, color: red, position: [0.50, -0.12, 0.0]}
    - {id: plate, type: plate, color: white, position: [0.55, 0.15, 0.0]}
  randomize: {position_jitter_m: 0.03, yaw_jitter_deg: 30}
instruction: Put the red cup on the plate.
steps:
  - {op: place, tool: cup, target: plate}
success:
  - {predicate: on, what: cup, support: plate}
  - {predicate: upright, what: cup, max_tilt_deg: 20}
faults:
  - {type: drop, at_s: 4.0}
limits:
  time_s: 60
