version: 1
name: pour_water
description: Pour the water from the red cup into the bowl.
seed: 0
scene:
  objects:
    - {id: cup, type: cup, color: red, position: [0.5, -0.12, 0.0], contents: {particles: 40}}
    - {id: bowl, type: bowl, color: yellow, position: [0.55, 0.15, 0.0]}
  randomize: {position_jitter_m: 0.03, yaw_jitter_deg: 20}
instruction: Pour the water from the red cup into the bowl.
steps:
  - {op: pour, tool: cup, target: bowl}
success:
  - {predicate: fraction_inside, what: cup.contents, container: bowl, at_least: 0.6}
limits: {time_s: 60}
