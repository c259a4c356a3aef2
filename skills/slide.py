"""A held drawer or a pulled object slides along one horizontal line: the line, and the constraint that
keeps the hand on it with a least stride per prediction (`aim: slide` of open, close and pull).

The line is seen, never read from the simulator: a drawer's slide is across its handle bar (the handle
grasp's pose at the step's start: a grasp from above closes its fingers across the bar, a grasp from the
front approaches along the slide); anything else is pulled toward the robot base from its grounded
centroid. Frames: world, metres; T_world_ee.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

import numpy as np

from bridgeact.geometry.shapes import toward_robot
from bridgeact.skills.constraints import slide_in_plane

if TYPE_CHECKING:  # type hints only
    from bridgeact.skills.context import SkillContext
    from bridgeact.skills.state import StepState
    from bridgeact.spec import Step

SLIDE_STRIDE_M = 0.05  # the least travel along the line one prediction asks (the flow may ask more)
SLIDE_MAX_STRIDE_M = 0.10  # the most


def _flat(v: np.ndarray) -> np.ndarray | None:
    h = np.array([v[0], v[1], 0.0])
    n = float(np.linalg.norm(h))
    return h / n if n > 0.3 else None


def slide_axis(T_grasp: np.ndarray, centroid: np.ndarray, drawer: bool) -> np.ndarray:
    """Unit horizontal direction (3,) that brings the held target toward the robot: a drawer's slide
    seen from the handle grasp `T_grasp` (T_world_ee: from above, its closing axis (TCP y) lies across
    the bar; from the front, its approach (TCP z) lies along the slide), else toward the robot base from
    the target's `centroid` (3,)."""
    toward = toward_robot(centroid)
    if not drawer:
        return toward
    R = T_grasp[:3, :3]
    u = _flat(R[:, 1]) if abs(R[2, 2]) > 0.7 else _flat(R[:, 2])
    if u is None or abs(float(u @ toward)) < 0.5:  # not a line the robot can pull along: toward the base
        return toward
    return u if u @ toward > 0 else -u


@dataclass(frozen=True)
class SlideAlong:
    """Each prediction's waypoints put on the slide line through the prediction's start `T0` (its height
    and orientation kept): the flow's travel along `sign`·axis, at least `SLIDE_STRIDE_M` and at most
    `SLIDE_MAX_STRIDE_M`, never past what is left of `distance_m` (+1 cm) from the step's start, ramped over
    the waypoints. `read()` → (unit axis (3,) toward the robot, T_world_ee at the step's start), or None:
    the waypoints kept in the horizontal plane (`slide_in_plane`)."""

    read: Callable[[], "tuple[np.ndarray, np.ndarray] | None"]
    sign: float  # +1: toward the robot (pull, open a drawer); −1: away (close a drawer)
    distance_m: float

    def __call__(self, waypoints: list[np.ndarray], T0: np.ndarray) -> list[np.ndarray]:
        seen = self.read()
        if seen is None or not waypoints:
            return slide_in_plane(waypoints, T0)
        axis, T_start = seen
        u = self.sign * axis
        done = float((T0[:3, 3] - T_start[:3, 3]) @ u)
        left = self.distance_m - done + 0.01
        flow = float((waypoints[-1][:3, 3] - T0[:3, 3]) @ u)
        most = min(SLIDE_MAX_STRIDE_M, max(left, 0.01))  # never past the distance asked
        stride = float(np.clip(flow, min(SLIDE_STRIDE_M, most), most))
        out, n = [], len(waypoints)
        for k in range(n):
            V = T0.copy()
            V[:3, 3] = T0[:3, 3] + u * stride * (k + 1) / n
            out.append(V)
        return out


def seen_slide(ctx: "SkillContext", state: "StepState", step: "Step") -> Callable[[], "tuple[np.ndarray, np.ndarray] | None"]:
    """() → (the pull's unit line toward the robot (3,), T_world_ee at the step's start), or None before
    the step's start is recorded."""
    def read():
        if state.T_start is None or state.target0 is None:
            return None
        drawer = ctx.objects[step.target].type == "drawer"
        return slide_axis(state.T_start, state.target0, drawer), state.T_start
    return read
