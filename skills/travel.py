"""How far the held hand has travelled toward (or away from) the robot since the step's start: the
post-condition of a pull, and of opening or closing a drawer. From the robot's own TCP and the
target's grounded start centroid (world frame, metres)."""
from __future__ import annotations

import numpy as np

from bridgeact.geometry.shapes import toward_robot
from bridgeact.skills.context import SkillContext
from bridgeact.skills.state import StepState
from bridgeact.spec import Step


def moved_hand(ctx: SkillContext, state: StepState, step: Step, sign: float, dist: float,
               axis: np.ndarray | None = None) -> str | None:
    """None once the hand moved `dist` (m) toward the robot (`sign` +1; −1: away; along the unit `axis`
    (3,) toward the robot where given, e.g. a drawer's seen slide): a drawer 90 % of it, or half of it
    and stopped (pushed to its stop); anything else 80 %. Else the reason."""
    u = toward_robot(state.target0) if axis is None else axis
    d = (ctx.robot.tcp()[:3, 3] - state.T_start[:3, 3]) @ (sign * u)
    if ctx.robot.gripper_width() < 0.003:
        return f"lost the {step.target} handle"
    if ctx.objects[step.target].type == "drawer":
        # 90 %: a learned flow closes the loop in small steps, and at 80 % it stops 12 cm out of 15, 0.58 of
        # the travel where open_drawer asks 0.6
        if d >= 0.9 * dist or (state.blocked and d >= 0.5 * dist):
            return None
        return f"hand moved {d * 100:.1f} cm and still moves freely, need {90 * dist:.1f} cm or the stop"
    return None if d >= 0.8 * dist else f"hand moved {d * 100:.1f} cm, need {80 * dist:.1f} cm"
