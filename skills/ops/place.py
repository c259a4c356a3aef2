"""place: put the held tool object on (or into) the target and let go, judged by where the object's seen
bottom and centre are against the support as grounded at the step's start. Its aim ends the carry over
the seen support's centre (`aim: target`), the flow deciding the path's height and when it comes down."""
from __future__ import annotations

import numpy as np

from dataclasses import dataclass
from typing import Callable

from bridgeact.geometry.shapes import footprint, support_height
from bridgeact.grounding.base import GroundingError
from bridgeact.skills.behaviours import held_model_points, held_or_seen_tool, observe_region_near
from bridgeact.skills.constraints import Constraint
from bridgeact.skills.context import SkillContext
from bridgeact.skills.plugin import Behaviour, FlowOp, PostCondition
from bridgeact.skills.release import Check, Release
from bridgeact.skills.state import StepState
from bridgeact.spec import Step
from bridgeact.spec.catalogue import GRASPABLE, SUPPORTS
from bridgeact.spec.ops import AFFORDANCES, OpSpec

SPEC = OpSpec("place", "o2o", SUPPORTS, tool_types=GRASPABLE, holds="tool", releases=True,
              params=AFFORDANCES["place"], description="put the held tool object on/in the target and let go")
PLACE_MARGIN_M, PLACE_WALL_M = 0.01, 0.01  # place's off-centre room: the margin kept, a container's wall
NEAR_M = 0.04  # the let-go object is looked for within this of the support's footprint


class Place(FlowOp):
    spec = SPEC
    reground_target = False  # the support does not move: judged as first seen (before the arm hides it)
    yaw_free = True  # a placed object may turn about the vertical: the arm's reach decides

    def tree_name(self, state: StepState, step: Step) -> str:
        return f"{state.index}: place {step.tool} on {step.target}"

    def target_part(self, step: Step) -> str | None:
        return None

    def start_nodes(self, ctx: SkillContext, state: StepState, step: Step) -> list[Behaviour]:
        return []

    def constraint(self, ctx: SkillContext, state: StepState, step: Step) -> Constraint | None:
        if self.value(step, "aim") == "flow":
            return None

        def target() -> np.ndarray | None:  # the support as first seen (`reground_target` is off)
            return None if state.target_region is None else state.target_region.points
        return CarryOverTarget(held_or_seen_tool(ctx, state, step), target)

    def post_condition(self, ctx: SkillContext, state: StepState, step: Step) -> PostCondition:
        return on_support(ctx, state, step, 0.03, 0.035)

    def ending(self, ctx: SkillContext, state: StepState, step: Step) -> list[Behaviour]:
        return [Release(ctx, state), Check(ctx, state, f"{step.tool} on {step.target}", on_support(ctx, state, step, 0.04, 0.02))]


def on_support(ctx: SkillContext, state: StepState, step: Step, xy_tol: float, z_tol: float) -> PostCondition:
    """The held object (freshly seen) over the support (as grounded at the step's start, before the arm
    and the object occlude it): off-centre by at most what keeps its footprint on the support (inside a
    hollow one's walls) with a margin, never stricter than `xy_tol`; its bottom within `z_tol` of a
    plate's top or a bowl's floor. While the hand holds it, its points are the hand's grasp-time model
    (the hand hides it, and a colour phrase may pick a lookalike), after the release a fresh view of
    the support and `NEAR_M` about it. Its bottom is the lower of its lowest seen points and its top less
    its tallest seen extent in the step (after the release the arm may hide all but its top)."""
    def check() -> str | None:
        tgt = state.target_region.points
        tool = held_model_points(ctx.read("/held_model"), step.tool, ctx.robot.tcp())  # in the hand: its model
        if tool is None:  # let go: seen over the support and about it (a lookalike elsewhere cannot answer)
            try:
                centre, radius = footprint(tgt)
                tool = observe_region_near(ctx, step.tool, centre, radius + NEAR_M).points
            except GroundingError as e:
                return str(e)
        surface, hollow = support_height(tgt)  # a plate's top, or a bowl's floor
        low, high = (float(v) for v in np.percentile(tool[:, 2], [3, 97]))
        state.tool_height = max(state.tool_height, high - low)  # its tallest view in this step
        gap = min(low, high - state.tool_height) - surface  # its bottom, where only its top is seen
        dxy = float(np.linalg.norm(tool[:, :2].mean(0) - tgt[:, :2].mean(0)))
        room = footprint(tgt)[1] - footprint(tool)[1] - (PLACE_WALL_M if hollow else 0.0) - PLACE_MARGIN_M
        if dxy > max(xy_tol, room):
            return f"{step.tool} is {dxy * 100:.1f} cm from above {step.target}'s centre"
        if not -0.02 <= gap <= z_tol + (0.02 if hollow else 0.0):
            where = "floor" if hollow else "top"
            return f"{step.tool}'s bottom is {gap * 100:.1f} cm from {step.target}'s {where}"
        return None
    return check


@dataclass(frozen=True)
class CarryOverTarget:
    """place: the carry ends over the seen support. Each waypoint is shifted horizontally by the offset
    of the held object's centre (with the hand at the prediction's last waypoint) from the support's
    seen centre, ramped over the prediction's waypoints, at most `max_shift_m`; while the object is not
    over the support (its footprint not inside the support's), a waypoint that would bring its bottom
    below `clear_m` above the support's top is raised to it, so the carry does not come down short or
    into a rim. The flow decides the path's height and when it comes down, the support where it ends.
    Camera only: `read_tool(T_world_ee)` → the held object's points (N, 3) with the hand there (the
    grasp-time model), `read_target()` → the support's points (M, 3) at the step's start; either None:
    the waypoints are kept."""
    relaxable = True  # FollowWaypoints drops it for a prediction the arm cannot follow

    read_tool: Callable[[np.ndarray], np.ndarray | None]
    read_target: Callable[[], np.ndarray | None]
    max_shift_m: float = 0.15  # per prediction
    clear_m: float = 0.02

    def __call__(self, waypoints: list[np.ndarray], T0: np.ndarray) -> list[np.ndarray]:
        tgt = self.read_target()
        if tgt is None or len(tgt) < 5 or not waypoints or self.read_tool(waypoints[-1]) is None:
            return waypoints
        centre = tgt[:, :2].mean(axis=0)  # (2,) where the post-condition judges the object's centre
        top = float(np.percentile(tgt[:, 2], 95))
        obj = self.read_tool(waypoints[-1])
        room = max(footprint(tgt)[1] - footprint(obj)[1], PLACE_MARGIN_M)
        d = centre - obj[:, :2].mean(axis=0)
        d *= min(1.0, self.max_shift_m / max(float(np.linalg.norm(d)), 1e-9))
        out, n = [], len(waypoints)
        for k, W in enumerate(waypoints):
            V = W.copy()
            V[:2, 3] += d * (k + 1) / n
            pts = self.read_tool(V)
            if float(np.linalg.norm(pts[:, :2].mean(axis=0) - centre)) > room:
                V[2, 3] += max(0.0, top + self.clear_m - float(pts[:, 2].min()))
            out.append(V)
        return out


PLUGIN = Place()
