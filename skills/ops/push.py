"""push: the closed hand behind the target (w.r.t. `direction`) slides it `distance_m` along the table,
judged by the target's seen centroid (or, while the arm hides it, how far the hand pushed)."""
from __future__ import annotations

import numpy as np

from bridgeact.geometry.shapes import push_contact, push_direction
from bridgeact.grounding.base import GroundingError
from bridgeact.skills.behaviours import observe_region
from bridgeact.skills.constraints import Constraint, PushAlong, slide_in_plane
from bridgeact.skills.context import SkillContext
from bridgeact.skills.grasp import grasp_pose
from bridgeact.skills.plugin import FlowOp, PostCondition
from bridgeact.skills.state import StepState
from bridgeact.spec import Step
from bridgeact.spec.catalogue import ARTICULATED, PUSHABLE
from bridgeact.spec.ops import AFFORDANCES, OpSpec

SPEC = OpSpec("push", "single", PUSHABLE + ARTICULATED, holds=None, params=AFFORDANCES["push"],
              description="push the target along the table without grasping it")
STANDOFF_M = 0.035  # the hand starts this far behind contact (the pre-contact pose's stand-off and more)


class Push(FlowOp):
    spec = SPEC
    precontact = True

    def precontact_pose(self, target: np.ndarray, step: Step, home_yaw: float = 0.0) -> np.ndarray:
        """At the contact height, a stand-off behind the target (N, 3) w.r.t. the push direction, the hand
        turned so its narrow side leads (TCP y, the closing axis, ⊥ the direction)."""
        u = push_direction(self.value(step, "direction"), target.mean(0))
        contact = push_contact(target, u)
        yaw = float(np.arctan2(u[1], u[0]))  # TCP y (closing axis) = Rz(yaw)·(0, −1, 0) ⊥ u: the narrow side leads
        yaw = (yaw - home_yaw + np.pi / 2) % np.pi - np.pi / 2 + home_yaw  # the symmetric flip nearest home
        return grasp_pose(contact, yaw)

    def record_start(self, ctx: SkillContext, state: StepState, step: Step) -> None:
        ctx.robot.set_gripper(0.0)  # a closed hand is the pusher

    def constraint(self, ctx: SkillContext, state: StepState, step: Step) -> Constraint | None:
        """A pushed object slides on its support, the hand at the contact height: along the step's direction
        (`aim: direction`), or wherever the flow moves the hand in that plane (`aim: flow`)."""
        if self.value(step, "aim") == "flow":
            return slide_in_plane

        def direction() -> np.ndarray | None:  # the target's centroid at the step's start fixes toward/away
            return None if state.target0 is None else push_direction(self.value(step, "direction"), state.target0)
        return PushAlong(direction)

    def post_condition(self, ctx: SkillContext, state: StepState, step: Step) -> PostCondition:
        dist = float(self.value(step, "distance_m"))

        def pushed() -> str | None:
            u = push_direction(self.value(step, "direction"), state.target0)
            try:
                c = observe_region(ctx, step.target).centroid
            except GroundingError as e:  # the arm hides it: judge by how far the hand has pushed
                if state.T_pre is None:
                    return str(e)
                hand = float((ctx.robot.tcp()[:3, 3] - state.T_pre[:3, 3]) @ u)
                need = dist + STANDOFF_M  # the stand-off before contact, then the distance
                return None if hand >= need else f"{e}; hand pushed {hand * 100:.1f} cm, need {need * 100:.1f} cm"
            d = float((c - state.target0) @ u)
            return None if d >= 0.7 * dist else f"{step.target} moved {d * 100:.1f} cm, need {70 * dist:.1f} cm"
        return pushed


PLUGIN = Push()
