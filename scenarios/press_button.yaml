version: 1
name: press_button
description: Press the red button.
seed: 0
scene:
  objects:
    - {id: button, type: button, color: red, position: [0.5, 0.0, 0.0]}
    - {id: cup, type: cup, position: [0.45, 0.2, 0.0]}
  randomize: {position_jitter_m: 0.03}
instruction: Press the red button.
steps:
  - {op: press, target: button}
success:
  - {predicate: pressed, what: button}
limits: {time_s: 20}
