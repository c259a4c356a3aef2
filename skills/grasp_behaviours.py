"""Grasp behaviours: plan a grasp on the grounded region, execute and verify it, and
the regrasp gate of the one-step recovery.

`PlanGrasp` chooses candidates by what the object is for (`skills.grasp_ops`: pour,
cut, hang_on), then handles (front / from above), then top-down antipodal, then rims;
`ExecuteGrasp` runs pregrasp → approach → close → verify (finger gap) with one regrasp
on the next candidate; `GraspLost` is SUCCESS only when a step failed because the hand
came up empty. Blackboard keys as in `skills.behaviours`.
"""
from __future__ import annotations

import numpy as np
from py_trees.common import Status

from grounding.base import GroundingError, Region
from skills.behaviours import StepBehaviour
from skills.context import SkillContext
from skills.grasp import GraspConfig, pregrasp, sample_grasps, sample_handle_grasps, sample_rim_grasps


def _obstacles(ctx: SkillContext, obs, exclude: str) -> np.ndarray:
    """Points of everything but the table, the robot and `exclude` (for grasp collision checks)."""
    pts = []
    for oid in ctx.objects:
        if oid == exclude:
            continue
        try:
            pts.append(ctx.grounder.ground(obs, oid, ctx.text(oid)).points)
        except GroundingError:
            continue
    return np.concatenate(pts) if pts else np.zeros((0, 3), np.float32)


class PlanGrasp(StepBehaviour):
    """Antipodal grasp sampling on the grounded target → `/step<i>/grasps` (best first)."""

    def __init__(self, ctx: SkillContext, step: int, object_id: str, purpose=None) -> None:
        super().__init__("Plan grasp", ctx, step, reads=("target_region", "obs"), writes=("grasps",))
        self.object_id, self.purpose = object_id, purpose  # purpose: the later Step using the object

    def update(self) -> Status:
        from skills.grasp_ops import purpose_grasps

        region: Region = self.get("target_region")
        # an op-specific grasp for the later step (pour, cut, hang_on), else None: the generic samplers
        cands = purpose_grasps(self.ctx, self.get("obs"), self.object_id, region.points, self.purpose)
        if cands is not None:
            pass
        elif region.part is not None and "handle" in region.part:  # a grounded handle: grasp it from the front
            cands = sample_handle_grasps(region.points, self.ctx.robot.reachable,
                                         facing=region.info.get("facing"), along=self._arc_score(region))
        else:
            obstacles = _obstacles(self.ctx, self.get("obs"), self.object_id)
            cands = sample_grasps(region.points, obstacles, self.ctx.robot.reachable, GraspConfig())
            if not cands:  # too wide to span: pinch the rim of an open container
                cands = sample_rim_grasps(region.points, obstacles, self.ctx.robot.reachable)
        if not cands:
            return self.fail("no reachable, collision-free grasp on the target")
        self.put("grasps", cands)
        if self.ctx.tracer is not None:
            self.ctx.tracer.log_grasp(f"/world/grasps/step{self.step}", cands[0].T_world_ee, cands[0].width_m)
        self.feedback_message = f"{len(cands)} candidates, best width {cands[0].width_m * 100:.1f} cm"
        return Status.SUCCESS


    def _arc_score(self, handle: Region):
        """For a hinged door about to be opened / closed: T_world_ee → 2 × the share of the door's
        coming turn (about the hinge seen in the object's points) the arm can follow; else None."""
        from flow.articulation import ARC_STEP_RAD, DOOR_RANGE_RAD, door_state, is_hinged, turned_pose

        op = getattr(self.purpose, "op", None)
        if op not in ("open", "close") or not is_hinged(self.ctx.text(self.object_id)):
            return None
        try:
            pts = self.ctx.grounder.ground(self.get("obs"), self.object_id, self.ctx.text(self.object_id)).points
        except GroundingError:
            return None
        seen = door_state(pts, handle.points.mean(axis=0))
        if seen is None:
            return None
        hinge, angle = seen
        frac = float(self.purpose.params.get("fraction", 0.8 if op == "open" else 0.05))
        turn = max(((frac + 0.02) * DOOR_RANGE_RAD - angle) if op == "open" else angle, np.radians(10.0))
        n = int(np.ceil(turn / ARC_STEP_RAD))  # the IK follows the arc in the flow's small steps
        ks = (n // 4, n // 2, 3 * n // 4, n)

        def score(T: np.ndarray) -> float:
            poses = [turned_pose(T, hinge, turn * k / n, op == "open") for k in range(1, n + 1)]
            ok = next((k for k in reversed(ks) if k and self.ctx.robot.reachable_chain([T] + poses[:k])), 0)
            return 2.0 * ok / n
        return score


class ExecuteGrasp(StepBehaviour):
    """pregrasp → approach → close → verify (finger gap); one regrasp with the next candidate."""

    PHASES = ("pregrasp", "approach", "close", "verify")

    def __init__(self, ctx: SkillContext, step: int, object_id: str) -> None:
        super().__init__("Execute grasp", ctx, step, reads=("grasps",), writes=("/held", "/held_model"))
        self.object_id = object_id

    def initialise(self) -> None:
        self.attempt, self.cand = 0, 0
        self._start()

    def _start(self) -> None:
        grasps = self.get("grasps")
        self.g = grasps[min(self.cand, len(grasps) - 1)]
        self.phase, self.t_phase = "open", self.ctx.robot.sim_time
        self.ctx.robot.set_gripper(self.g.open_m)

    def _go(self, phase: str, T: np.ndarray, speed: float = 1.0) -> None:
        self.phase, self.t_phase = phase, self.ctx.robot.sim_time
        self.ctx.robot.move_to(T, speed)

    def update(self) -> Status:
        r, now = self.ctx.robot, self.ctx.robot.sim_time
        try:
            if self.phase == "open" and now - self.t_phase > 0.3:
                self._go("pregrasp", self.g.pregrasp())
            elif self.phase == "pregrasp" and r.motion_done():
                self._go("approach", self.g.T_world_ee, speed=0.4)
            elif self.phase == "approach" and r.motion_done():
                r.set_gripper(0.0)
                self.phase, self.t_phase = "close", now
            elif self.phase == "close" and now - self.t_phase > 0.6:
                w = r.gripper_width()
                if w > 0.003:
                    self.put("/held", self.object_id)
                    model = None  # the object's points as planned, in the TCP frame (moves with the hand)
                    if self.g.object_points is not None:
                        T_ee_world = np.linalg.inv(r.tcp())
                        model = (self.object_id, self.g.object_points @ T_ee_world[:3, :3].T + T_ee_world[:3, 3])
                    self.put("/held_model", model)
                    self.feedback_message = f"holding, finger gap {w * 100:.1f} cm"
                    return Status.SUCCESS
                if self.attempt >= 1:
                    return self.fail(f"grasp missed twice (finger gap {w * 1000:.0f} mm)")
                self.attempt += 1
                self.cand += 1
                self.ctx.recover(self.step, f"grasp missed (gap {w * 1000:.0f} mm); regrasp with candidate {self.cand}")
                r.set_gripper(0.08)
                self._go("retreat", pregrasp(r.commanded_tcp(), 0.08))
            elif self.phase == "retreat" and r.motion_done():
                self._start()
        except Exception as e:  # Unreachable and friends: report, never crash the tree
            return self.fail(f"{self.phase}: {e}")
        self.feedback_message = self.phase
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID:
            self.ctx.robot.hold()


class GraspLost(StepBehaviour):
    """Recovery gate: SUCCESS (go and regrasp) only when the step failed because the hand is empty."""

    def __init__(self, ctx: SkillContext, step: int, object_id: str) -> None:
        super().__init__("Grasp lost?", ctx, step, writes=("/held", "/held_model"))
        self.object_id = object_id

    def update(self) -> Status:
        if self.ctx.robot.gripper_width() >= 0.003:
            self.feedback_message = "the hand still holds something: no regrasp"
            return Status.FAILURE
        self.put("/held", None)
        self.put("/held_model", None)
        self.ctx.recover(self.step, f"grasp on `{self.object_id}` lost; regrasp once and retry the step")
        self.ctx.robot.set_gripper(0.08)
        return Status.SUCCESS
