version: 1
name: place_plate_occluded
description: Put the red cup on the plate; the plate is hidden from the camera from 3 s to 12 s (fault injection).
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
faults:
  - {type: occlude, what: plate, from_s: 3.0, to_s: 12.0}
limits:
  time_s: 60
