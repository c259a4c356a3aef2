version: 1
name: hang_mug
description: Hang the white mug on the hook by its handle.
seed: 0
scene:
  camera: {position: [0.2, -0.8, 0.6], look_at: [0.55, 0.0, 0.15]}
  objects:
    - {id: mug, type: mug, color: white, position: [0.45, -0.15, 0.0]}
    - {id: hook, type: hook, color: gray, position: [0.68, 0.12, 0.0]}
  randomize: {position_jitter_m: 0.03, yaw_jitter_deg: 40}
instruction: Hang the mug on the hook.
steps:
  - {op: hang_on, tool: mug, target: hook}
success:
  - {predicate: hung, what: mug, on: hook}
limits: {time_s: 60}
