"""place: carry the held tool over the target, lower it on/into it, let go, back off.

Into a bowl or basket: onto its floor; into an open drawer: onto the middle of the part of its tray
that is out of the carcass; onto anything else: onto its top.
"""
from __future__ import annotations

import numpy as np

from bridgeact.runtime.props_state import joint_fraction_of
from bridgeact.runtime.scripted.core import (Gripper, Move, ScriptContext, aabb, carry, centre_xy, offset, part,
                                   require_held, translated)
from bridgeact.spec import Step

INTO = ("bowl", "basket")  # containers: put it inside, on the floor


def target_spot(sc: ScriptContext, target: str) -> tuple[np.ndarray, float, float]:
    """(where over the target the tool goes (xy), the target's top z, the z the tool's bottom goes to)."""
    b = sc.world.objects[target]
    slo, shi = aabb(sc, target)
    if "tray" in b.state:  # an open drawer
        lo, hi = b.joint_range
        out = min(joint_fraction_of(sc.world, target) * (hi - lo), b.state["tray"]["x"][1] - b.state["tray"]["x"][0])
        D = part(sc, target, "drawer")  # the drawer link at its front panel, x into the carcass
        c = D @ np.array([b.state["tray"]["x"][0] + out / 2, 0.0, 0.0, 1.0])
        return c[:2], float(shi[2]), float(D[2, 3] + 0.01 + 0.02)
    goal = slo[2] + 0.02 if b.spec.type in INTO else shi[2] + 0.006
    return centre_xy(sc, target), float(shi[2]), float(goal)


def script(sc: ScriptContext, step: Step, i: int):
    tool, target = step.tool, step.target
    require_held(sc, tool)
    spot, top, goal = target_spot(sc, target)
    lo, _ = aabb(sc, tool)
    lift = max(top + 0.06 - lo[2], 0.03)
    yield Move(translated(sc.robot.commanded_tcp(), (0, 0, lift)), speed=0.6)
    d = spot - centre_xy(sc, tool)
    yield from carry(sc, translated(sc.robot.commanded_tcp(), (d[0], d[1], 0)), speed=0.6, held=tool)
    require_held(sc, tool)
    lo, _ = aabb(sc, tool)
    spot, _, goal = target_spot(sc, target)
    d = spot - centre_xy(sc, tool)
    yield Move(translated(sc.robot.commanded_tcp(), (d[0], d[1], goal - lo[2])), speed=0.25, tol=0.01,
               timeout=4.0)
    yield Gripper(sc.emb.max_width_m, 0.5)
    sc.held = None
    yield Move(offset(sc.robot.commanded_tcp(), 0.10), speed=0.6, tol=0.02)
