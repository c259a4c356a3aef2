"""pour: carry the held container over the target, tilt it about its lip, hold, tilt back.

The grasp (style `side`) put the approach axis along the tilt axis (horizontal,
perpendicular to the pour direction), so the tilt is a roll about the approach
axis through the lip point nearest the target.
"""
from __future__ import annotations

import math

import numpy as np

from bridgeact.runtime.scripted.core import (Move, ScriptContext, Wait, aabb, base_frame, carry, centre_xy,
                                   require_held, rotate_about, translated)
from bridgeact.skills.registry import param
from bridgeact.spec import Step


def script(sc: ScriptContext, step: Step, i: int):
    tool, target = step.tool, step.target
    require_held(sc, tool)
    angle = math.radians(float(param(step, "angle_deg")))
    tb = sc.world.objects[tool]
    R = tb.spec.size["radius"]
    slo, shi = aabb(sc, target)
    lo, hi = aabb(sc, tool)
    lift = max(shi[2] + 0.02 - lo[2], 0.03)
    yield Move(translated(sc.robot.commanded_tcp(), (0, 0, lift)), speed=0.5)
    c_t, c = centre_xy(sc, target), centre_xy(sc, tool)
    d = (c_t - c) / np.linalg.norm(c_t - c)
    B = base_frame(sc, tool)
    lip = B[:3, 3] + B[:3, 2] * tb.height + np.array([*(d * R), 0.0])
    r_t = max(sc.world.objects[target].inner_radius, 0.03)
    # Lip over the target's inner part, high enough that the upright cup clears the rim.
    goal = np.array([*(c_t - d * 0.3 * r_t), shi[2] + tb.height + 0.012])
    yield from carry(sc, translated(sc.robot.commanded_tcp(), goal - lip), speed=0.4, held=tool)
    require_held(sc, tool)
    B = base_frame(sc, tool)
    lip = B[:3, 3] + B[:3, 2] * tb.height + np.array([*(d * R), 0.0])
    axis = np.array([-d[1], d[0], 0.0])  # z × d: rotating about it tips the opening toward d
    T0 = sc.robot.commanded_tcp()
    n = 12
    for k in range(1, n + 1):
        yield Move(rotate_about(T0, axis, angle * k / n, lip), speed=0.35, blend=None if k == n else 0.01,
                   tol=0.02, timeout=3.0)
    yield Wait(2.0)
    for k in range(n - 1, -1, -1):
        yield Move(rotate_about(T0, axis, angle * k / n, lip), speed=0.5, blend=None if k == 0 else 0.01,
                   tol=0.02, timeout=3.0)
    yield Wait(0.3)
    require_held(sc, tool)
