version: 1
name: multi_open_press_close
description: Open the drawer, press the button, then close the drawer again.
seed: 0
scene:
  camera: {position: [0.15, -0.8, 0.6], look_at: [0.55, 0.0, 0.1]}
  objects:
    - {id: drawer, type: drawer, color: brown, position: [0.74, 0.1, 0.0]}
    - {id: button, type: button, color: red, position: [0.45, -0.22, 0.0]}
instruction: Open the drawer, press the button and close the drawer.
steps:
  - {op: open, target: drawer}
  - {op: press, target: button}
  - {op: close, target: drawer}
success:
  - {predicate: pressed, what: button}
  - {predicate: joint_fraction, what: drawer, at_most: 0.1}
limits: {time_s: 90}
