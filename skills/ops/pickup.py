"""pickup: lift the grasped target off its support by `height_m`, judged by the target's seen bottom. Its
aim takes the lift up to `height_m` (`lift: height`), the flow deciding the path."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from py_trees.common import Status

from bridgeact.grounding.base import GroundingError
from bridgeact.skills.behaviours import StepBehaviour, observe_region
from bridgeact.skills.constraints import Constraint
from bridgeact.skills.context import SkillContext
from bridgeact.skills.plugin import Behaviour, FlowOp, PostCondition
from bridgeact.skills.release import Check
from bridgeact.skills.state import StepState
from bridgeact.spec import Step
from bridgeact.spec.catalogue import GRASPABLE
from bridgeact.spec.ops import AFFORDANCES, OpSpec

SPEC = OpSpec("pickup", "single", GRASPABLE, holds="target", params=AFFORDANCES["pickup"],
              description="lift the grasped target off its support")
LIFTED = 0.8  # lifted: the target's bottom up by this share of `height_m`
LIFT_MARGIN_M = 0.01  # the closed loop lifts this much past it, so the fresh view's check is not a coin toss


def seen_bottom(ctx: SkillContext, oid: str) -> float:
    """z of the target's 3rd-percentile point in a fresh observation (GroundingError when not seen)."""
    return float(np.percentile(observe_region(ctx, oid).points[:, 2], 3))


class RecordStartHeight(StepBehaviour):
    """The target's seen bottom before the lift → the step's `start_bottom`."""

    def __init__(self, ctx: SkillContext, state: StepState, object_id: str) -> None:
        super().__init__("Record start height", ctx, state)
        self.object_id = object_id

    def update(self) -> Status:
        try:
            self.state.start_bottom = max(seen_bottom(self.ctx, self.object_id), 0.0)
        except GroundingError as e:
            self.feedback_message = str(e)
            return Status.FAILURE
        return Status.SUCCESS


class Pickup(FlowOp):
    spec = SPEC

    def tree_name(self, state: StepState, step: Step) -> str:
        return f"{state.index}: pickup {step.target}"

    def start_nodes(self, ctx: SkillContext, state: StepState, step: Step) -> list[Behaviour]:
        return [RecordStartHeight(ctx, state, step.target)]

    def flow_check(self, flow: np.ndarray, rows: np.ndarray) -> str | None:
        if float(np.median(flow[rows, -1, 2] - flow[rows, 0, 2])) < 0.005:
            return "pickup flow does not go up"
        return None

    def constraint(self, ctx: SkillContext, state: StepState, step: Step) -> Constraint | None:
        if self.value(step, "lift") == "flow":
            return None

        def bottom_gain() -> float | None:  # how far the seen bottom is below its goal, at the prediction's start
            if state.start_bottom is None or state.target_region is None:
                return None
            b = float(np.percentile(state.target_region.points[:, 2], 3))
            return state.start_bottom + float(self.value(step, "height_m")) - b
        return LiftToHeight(bottom_gain)

    def post_condition(self, ctx: SkillContext, state: StepState, step: Step) -> PostCondition:
        return self.lifted(ctx, state, step, LIFT_MARGIN_M)

    def lifted(self, ctx: SkillContext, state: StepState, step: Step, margin_m: float = 0.0) -> PostCondition:
        """The target's seen bottom up by `LIFTED` of `height_m` (plus `margin_m`) since the step's start."""
        height = float(self.value(step, "height_m"))

        def lifted() -> str | None:
            if ctx.robot.gripper_width() < 0.003:
                return "grasp lost during pickup"
            try:
                b = seen_bottom(ctx, step.target)
            except GroundingError as e:
                return str(e)
            need = (state.start_bottom or 0.0) + LIFTED * height + margin_m
            return None if b >= need else f"target bottom at {b:.3f} m, need ≥ {need:.3f} m"
        return lifted

    def ending(self, ctx: SkillContext, state: StepState, step: Step) -> list[Behaviour]:
        height = float(self.value(step, "height_m"))
        return [Check(ctx, state, f"{step.target} lifted ≥ {LIFTED * height:.2f} m", self.lifted(ctx, state, step))]


@dataclass(frozen=True)
class LiftToHeight:
    """pickup: the lift goes up to `height_m`. Where a prediction's last waypoint leaves the target's
    seen bottom below its start bottom plus `height_m`, its waypoints are raised, ramped, by what is
    missing (at most `max_raise_m` per prediction); never lowered. The flow decides the path, the goal
    height how high it ends. Camera only: `read_gain()` → the goal less the target's seen bottom at the
    prediction's start (its region re-grounded there), or None: the waypoints are kept."""
    relaxable = True  # FollowWaypoints drops it for a prediction the arm cannot follow

    read_gain: Callable[[], float | None]
    max_raise_m: float = 0.1

    def __call__(self, waypoints: list[np.ndarray], T0: np.ndarray) -> list[np.ndarray]:
        gain = self.read_gain()
        if gain is None or not waypoints:
            return waypoints
        short = float(np.clip(T0[2, 3] + gain - waypoints[-1][2, 3], 0.0, self.max_raise_m))
        out, n = [], len(waypoints)
        for k, W in enumerate(waypoints):
            V = W.copy()
            V[2, 3] += short * (k + 1) / n
            out.append(V)
        return out


PLUGIN = Pickup()
