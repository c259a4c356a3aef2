"""pull: drag the held target `distance_m` toward the robot (a drawer along its slide), judged by the
hand's own travel; with `aim: slide` the hand keeps to the pull's seen line (skills/slide.py)."""
from __future__ import annotations

from bridgeact.skills.constraints import Constraint, slide_in_plane
from bridgeact.skills.context import SkillContext
from bridgeact.skills.plugin import FlowOp, PostCondition
from bridgeact.skills.slide import SlideAlong, seen_slide
from bridgeact.skills.state import StepState
from bridgeact.skills.travel import moved_hand
from bridgeact.spec import Step
from bridgeact.spec.catalogue import PUSHABLE
from bridgeact.spec.ops import AFFORDANCES, OpSpec

SPEC = OpSpec("pull", "single", ("drawer",) + PUSHABLE, holds="target", releases=True, region="handle",
              params=AFFORDANCES["pull"], description="pull the target toward the robot")


class Pull(FlowOp):
    spec = SPEC

    def constraint(self, ctx: SkillContext, state: StepState, step: Step) -> Constraint | None:
        if self.value(step, "aim") == "slide":
            return SlideAlong(seen_slide(ctx, state, step), +1.0, float(self.value(step, "distance_m")))
        return slide_in_plane if ctx.objects[step.target].type == "drawer" else None  # a held drawer slides

    def post_condition(self, ctx: SkillContext, state: StepState, step: Step) -> PostCondition:
        dist = float(self.value(step, "distance_m"))
        read = seen_slide(ctx, state, step)

        def check() -> str | None:
            seen = read() if self.value(step, "aim") == "slide" else None
            return moved_hand(ctx, state, step, +1.0, dist, None if seen is None else seen[0])
        return check


PLUGIN = Pull()
