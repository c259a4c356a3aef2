"""Operation subtrees: one factory per op, registered in the skill registry.

Each op becomes Sequence[Ground → (Grasp) → PredictFlow → VerifyFlow →
Execute → Check]. Post-conditions are judged from fresh observations (the
grounded points), never from simulator state.
"""
from __future__ import annotations

from typing import Callable

import numpy as np
import py_trees

from grounding.base import GroundingError
from runtime.spec import Step
from skills.behaviours import (Check, ExecuteFlow, ExecuteGrasp, Ground, PlanGrasp, PredictFlow, Release,
                               VerifyFlow)
from skills.context import SkillContext
from skills.registry import FACTORIES, register_factory


def _observe_region(ctx: SkillContext, oid: str):
    obs = ctx.robot.observe()
    return ctx.grounder.ground(obs, oid, ctx.text(oid))


def _seq(name: str, children: list[py_trees.behaviour.Behaviour]) -> py_trees.composites.Sequence:
    return py_trees.composites.Sequence(name=name, memory=True, children=children)


def _instruction(step: Step, ctx: SkillContext) -> str:
    tool = f" {ctx.text(step.tool)} onto/into" if step.tool else ""
    return f"{step.op}{tool} the {ctx.text(step.target)}".replace("_", " ")


@register_factory("grasp")
def grasp_tree(ctx: SkillContext, i: int, step: Step) -> py_trees.behaviour.Behaviour:
    return _seq(f"{i}: grasp {step.target}", [
        Ground(ctx, i, "target", step.target, step.region),
        PlanGrasp(ctx, i, step.target),
        ExecuteGrasp(ctx, i, step.target),
    ])


@register_factory("pickup")
def pickup_tree(ctx: SkillContext, i: int, step: Step) -> py_trees.behaviour.Behaviour:
    height = float(step.params.get("height_m", 0.15))
    ground = Ground(ctx, i, "target", step.target)
    state: dict[str, float] = {}

    def bottom() -> float:
        return float(np.percentile(_observe_region(ctx, step.target).points[:, 2], 3))

    def lifted() -> str | None:
        if ctx.robot.gripper_width() < 0.003:
            return "grasp lost during pickup"
        state.setdefault("start", 0.0)
        try:
            b = bottom()
        except GroundingError as e:
            return str(e)
        need = state["start"] + 0.8 * height
        return None if b >= need else f"target bottom at {b:.3f} m, need ≥ {need:.3f} m"

    class _Start(py_trees.behaviour.Behaviour):
        def update(self) -> py_trees.common.Status:
            try:
                state["start"] = max(bottom(), 0.0)
            except GroundingError as e:
                self.feedback_message = str(e)
                return py_trees.common.Status.FAILURE
            return py_trees.common.Status.SUCCESS

    predict = PredictFlow(ctx, i, "pickup", step.params, _instruction(step, ctx))
    return _seq(f"{i}: pickup {step.target}", [
        ground, _Start("Record start height"), predict, VerifyFlow(ctx, i, "pickup", predict),
        ExecuteFlow(ctx, i, "pickup", predict, [ground], lifted),
        Check(ctx, i, f"{step.target} lifted ≥ {0.8 * height:.2f} m", lifted),
    ])


@register_factory("place")
def place_tree(ctx: SkillContext, i: int, step: Step) -> py_trees.behaviour.Behaviour:
    assert step.tool is not None
    g_tool = Ground(ctx, i, "tool", step.tool)
    g_target = Ground(ctx, i, "target", step.target)
    predict = PredictFlow(ctx, i, "place", step.params, _instruction(step, ctx))

    def relation(xy_tol: float, z_tol: float) -> Callable[[], str | None]:
        def check() -> str | None:
            # The support does not move during place: judge against its region as grounded
            # at the start of the step, before the arm and the held object occlude it.
            tgt = py_trees.blackboard.Blackboard.get(f"/step{i}/target_region").points
            try:
                tool = _observe_region(ctx, step.tool).points
            except GroundingError as e:
                return str(e)
            top = float(np.percentile(tgt[:, 2], 95))
            gap = float(np.percentile(tool[:, 2], 3)) - top
            dxy = float(np.linalg.norm(tool[:, :2].mean(0) - tgt[:, :2].mean(0)))
            if dxy > xy_tol:
                return f"{step.tool} is {dxy * 100:.1f} cm from above {step.target}'s centre"
            if not -0.02 <= gap <= z_tol:
                return f"{step.tool}'s bottom is {gap * 100:.1f} cm from {step.target}'s top"
            return None
        return check

    return _seq(f"{i}: place {step.tool} on {step.target}", [
        g_tool, g_target, predict, VerifyFlow(ctx, i, "place", predict),
        ExecuteFlow(ctx, i, "place", predict, [g_tool], relation(0.03, 0.035)),
        Release(ctx, i),
        Check(ctx, i, f"{step.tool} on {step.target}", relation(0.04, 0.02)),
    ])


def build_tree(ctx: SkillContext, steps: list[Step]) -> py_trees.composites.Sequence:
    """compose(plan) → Sequence of one subtree per operation."""
    children = []
    for i, s in enumerate(steps):
        if s.op not in FACTORIES:
            raise NotImplementedError(f"op `{s.op}` has no behaviour in this version "
                                      f"(available: {', '.join(FACTORIES)})")
        children.append(FACTORIES[s.op](ctx, i, s))
    return _seq("plan", children)


def build_affordance_tree(ctx: SkillContext, steps: list[Step], world: object = None) -> py_trees.composites.Sequence:
    """Policy `affordance`: the world handle is ignored — only ctx.robot (a real robot's view) is used."""
    return build_tree(ctx, steps)
