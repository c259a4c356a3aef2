version: 1
name: press_big_button
description: Press the big green button.
seed: 0
scene:
  objects:
    - {id: button, type: button, color: green, position: [0.58, -0.15, 0.0], size: {radius: 0.045, height: 0.04}}
instruction: Press the green button.
steps:
  - {op: press, target: button}
success:
  - {predicate: pressed, what: button}
limits: {time_s: 20}
