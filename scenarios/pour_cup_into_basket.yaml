version: 1
name: pour_cup_into_basket
description: Pour the water from the blue (smaller) cup into the basket.
seed: 0
scene:
  objects:
    - {id: cup, type: cup, color: blue, position: [0.45, 0.12, 0.0], size: {radius: 0.028, height: 0.1}, contents: {particles: 30}}
    - {id: basket, type: basket, position: [0.58, -0.12, 0.0]}
  randomize: {position_jitter_m: 0.03}
instruction: Pour the water from the blue cup into the basket.
steps:
  - {op: pour, tool: cup, target: basket}
success:
  - {predicate: fraction_inside, what: cup.contents, container: basket, at_least: 0.6}
limits: {time_s: 60}
