"""press: closed fingertips straight down on the cap, past the switch point, then up. The hand turns
about the vertical (from the home yaw, in 45° steps) until it is clear of the objects around."""
from __future__ import annotations

import numpy as np

from bridgeact.runtime.scripted.clearance import first_clear_yaw
from bridgeact.runtime.scripted.core import (Gripper, Move, ScriptContext, ScriptFailure, Wait, base_frame, choose_flip,
                                   free_yaws, obstacle_boxes, top_down)
from bridgeact.spec import Step


def script(sc: ScriptContext, step: Step, i: int):
    oid = step.target
    b = sc.world.objects[oid]
    B = base_frame(sc, oid)
    top = (B @ np.array([*b.state["cap_top_local"], 1.0]))[:3]
    tip = sc.emb.tip_offset_m
    z_down = top[2] + tip - b.state["travel_m"] - 0.003
    yaw = first_clear_yaw(np.array([top[0], top[1], z_down]), free_yaws(), obstacle_boxes(sc, oid))
    above = choose_flip(sc, top_down(top + np.array([0, 0, 0.06 + tip]), yaw))
    down = above.copy()
    down[2, 3] = z_down
    yield Gripper(0.0, 0.3)
    yield Move(above, speed=1.0)
    yield Move(down, speed=0.12, tol=1.0, timeout=3.0)
    yield Wait(0.3)
    yield Move(above, speed=0.5, tol=0.02)
    if not b.state.get("pressed"):
        raise ScriptFailure(f"`{oid}` did not reach its switch point "
                            f"({b.state.get('max_depression', 0) * 1000:.1f} mm pressed)")
