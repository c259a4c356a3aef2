version: 1
name: multi_pour_then_place
description: Pour the cup's water into the bowl, then put the cup on the plate.
seed: 0
scene:
  objects:
    - {id: cup, type: cup, color: red, position: [0.48, -0.05, 0.0], contents: {particles: 30}}
    - {id: bowl, type: bowl, color: yellow, position: [0.55, 0.2, 0.0]}
    - {id: plate, type: plate, color: white, position: [0.5, -0.26, 0.0]}
  randomize: {position_jitter_m: 0.02}
instruction: Pour the water into the bowl, then put the cup on the plate.
steps:
  - {op: grasp, target: cup}
  - {op: pour, tool: cup, target: bowl}
  - {op: place, tool: cup, target: plate}
success:
  - {predicate: fraction_inside, what: cup.contents, container: bowl, at_least: 0.6}
  - {predicate: on, what: cup, support: plate}
limits: {time_s: 90}
