"""Grasp behaviours: plan a grasp on the grounded region, execute and verify it, and the regrasp gate
of the one-step recovery.

`PlanGrasp` chooses candidates by what the object is for — the op that uses it next answers
(`OpPlugin.tool_grasps`: pour, cut, hang_on; `OpPlugin.handle_grasp_score`: a door's arc) —, then
handles (front / from above), then top-down antipodal, then rims; `ExecuteGrasp` runs (from above the
scene, skills/approach.py) pregrasp → approach → close → verify (finger gap), each motion phase under
a sim-time limit, with one regrasp on the next candidate; `GraspLost` is SUCCESS only when a step failed
because the hand came up empty.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
from py_trees.common import Status

from bridgeact.geometry.articulation import PRISMATIC_WORDS, is_hinged
from bridgeact.geometry.leaf import leaf_bar
from bridgeact.grounding.base import GroundingError, Region
from bridgeact.skills.approach import approach_legs, phase_limit_s, scene_cloud, scene_top
from bridgeact.skills.behaviours import StepBehaviour
from bridgeact.skills.context import SkillContext
from bridgeact.skills.grasp import GraspConfig, sample_grasps, sample_handle_grasps, sample_rim_grasps
from bridgeact.skills.registry import OPS
from bridgeact.skills.state import StepState
from bridgeact.spec import Step
from bridgeact.spec.catalogue import TYPE_SIZES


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
    """Grasp candidates on the grounded target → the step's `grasps` (best first). `purpose`: the later
    step that uses the grasped object (its op may choose the grasp)."""

    def __init__(self, ctx: SkillContext, state: StepState, object_id: str, purpose: Step | None = None) -> None:
        super().__init__("Plan grasp", ctx, state)
        self.object_id, self.purpose = object_id, purpose

    def update(self) -> Status:
        region: Region = self.state.target_region
        obs, purpose = self.state.obs, self.purpose
        plugin = OPS.get(purpose.op) if purpose is not None else None
        cands = None
        if plugin is not None and purpose.tool == self.object_id:  # the tool of the later op: its grasp
            cands = plugin.tool_grasps(self.ctx, obs, region.points, purpose)
        leaf = None
        if cands is None:
            found = self._leaf_bar(plugin, region, obs)
            if found is not None:
                region, leaf = found
        if cands is not None:
            pass
        elif (region.part is not None and "handle" in region.part) or self._handle_wanted(plugin):
            # a grounded handle (or the whole object where the handle was asked for and not found: its bar
            # is the front-most of it): grasp it from the front
            score = plugin.handle_grasp_score(self.ctx, purpose, region, obs) if plugin is not None else None
            cands = sample_handle_grasps(region.points, self.ctx.robot.reachable,
                                         facing=region.info.get("facing"), along=score, door_normal=leaf)
        else:
            obstacles = _obstacles(self.ctx, obs, self.object_id)
            cands = sample_grasps(region.points, obstacles, self.ctx.robot.reachable, GraspConfig())
            if not cands:  # too wide to span: pinch the rim of an open container
                cands = sample_rim_grasps(region.points, obstacles, self.ctx.robot.reachable)
            for c in cands:  # the held model: the object as grounded now (a held one is hidden by the hand)
                c.object_points = region.points if c.object_points is None else c.object_points
        if not cands:
            return self.fail("no reachable, collision-free grasp on the target")
        self.state.grasps = cands
        if self.ctx.tracer is not None:
            self.ctx.tracer.log_grasp(f"/world/grasps/step{self.step}", cands[0].T_world_ee, cands[0].width_m)
        self.feedback_message = f"{len(cands)} candidates, best width {cands[0].width_m * 100:.1f} cm"
        return Status.SUCCESS


    def _leaf_bar(self, plugin, region: Region, obs) -> tuple[Region, np.ndarray] | None:
        """The later op grasps its target by the handle and the object's front is a door leaf tilted
        down (a bottom-hinged door part open, its bar hidden under the leaf: `leaf_bar`): the bar as a
        region of points along it (N, 3) and the leaf's outward normal (3,); else None."""
        if plugin is None or self.purpose.target != self.object_id or plugin.spec.region != "handle" \
                or not is_hinged(self.ctx.text(self.object_id)):
            return None
        pts = region.points
        if region.part is not None:  # a grounded handle: the leaf is in the whole object
            try:
                pts = self.ctx.grounder.ground(obs, self.object_id, self.ctx.text(self.object_id)).points
            except GroundingError:
                return None
        width = TYPE_SIZES.get(self.ctx.objects[self.object_id].type, {}).get("y", 0.4)
        seen = leaf_bar(pts, obs.T_world_cam[:3, 3], width)
        if seen is None:
            return None
        centre, axis, normal = seen
        bar = centre + np.outer(np.linspace(-0.06, 0.06, 25), axis)  # (25, 3)
        facing = np.array([normal[0], normal[1], 0.0])
        return replace(region, part="handle", points=bar, recovered=False, info={**region.info, "facing": facing}), normal

    def _handle_wanted(self, plugin) -> bool:
        """The later op grasps its target, a drawer, by the handle: a recovered region is the whole
        drawer, and its handle the part of it standing furthest out (a hinged door's edge may stand out
        further than its bar once it swings: not there)."""
        return plugin is not None and self.purpose.target == self.object_id and plugin.spec.region == "handle" \
            and self.ctx.objects[self.object_id].type in PRISMATIC_WORDS


class ExecuteGrasp(StepBehaviour):
    """open → (lift → above) → pregrasp → approach → close → verify (finger gap); one regrasp with
    the next candidate when the grasp misses or a motion phase is blocked (its sim-time limit passes).

    The hand comes down onto the pregrasp from above everything grounded on the table (open
    doors, drawers): straight-line TCP moves through the scene would run into them."""

    moves_arm = True

    PHASES = ("open", "lift", "above", "pregrasp", "approach", "close", "verify")
    V_LIN = 0.35  # m/s, the controller's TCP speed at speed 1 (runtime.control.Limits.v_lin)
    # a phase past its time limit this close to its goal counts as reached (the fingers close about
    # the grasp with centimetres to spare; the finger gap verifies it)
    SETTLED_M = {"lift": 0.004, "above": 0.004, "pregrasp": 0.004, "approach": 0.01}

    def __init__(self, ctx: SkillContext, state: StepState, object_id: str) -> None:
        super().__init__("Execute grasp", ctx, state, writes=("/held", "/held_model"))
        self.object_id = object_id

    def initialise(self) -> None:
        self.attempt, self.cand = 0, 0
        self._start()

    def _start(self) -> None:
        grasps = self.state.grasps
        self.g = grasps[min(self.cand, len(grasps) - 1)]
        self.phase, self.t_phase, self.limit_s = "open", self.ctx.robot.sim_time, 0.3
        self.ctx.robot.set_gripper(self.g.open_m)
        self.legs = approach_legs(self.ctx.robot.commanded_tcp(), self.g.pregrasp(), self.g.T_world_ee,
                                  scene_top(self.ctx.memory), scene_cloud(self.ctx.memory))

    def _go(self, phase: str, T: np.ndarray, speed: float = 1.0) -> None:
        """Start the motion of `phase` to T_world_ee, with a sim-time limit from its length."""
        dist = float(np.linalg.norm(T[:3, 3] - self.ctx.robot.commanded_tcp()[:3, 3]))
        self.phase, self.t_phase, self.T_goal = phase, self.ctx.robot.sim_time, T
        self.limit_s = phase_limit_s(dist, speed, self.V_LIN)
        self.ctx.robot.move_to(T, speed)

    def _next_leg(self) -> None:
        while self.legs:
            phase, T, speed = self.legs.pop(0)
            if phase in ("lift", "above") and not self.ctx.robot.reachable(T):
                continue  # a via point is a convenience: skip it where the arm cannot go
            self._go(phase, T, speed)
            return
        r = self.ctx.robot
        r.set_gripper(0.0)
        self.phase, self.t_phase, self.limit_s = "close", r.sim_time, 0.6

    def _blocked(self, why: str) -> Status | None:
        """A phase did not finish: retreat and regrasp with the next candidate once, else fail."""
        r = self.ctx.robot
        if self.attempt >= 1 or self.phase == "retreat":
            return self.fail(f"{self.phase}: {why}")
        self.attempt += 1
        self.cand += 1
        self.ctx.recover(self.step, f"grasp {why}; regrasp with candidate {self.cand}")
        r.set_gripper(self.g.open_m)
        a = np.array([0.0, 0.0, -1.0]) if self.g.approach is None else np.asarray(self.g.approach, float)
        back = r.commanded_tcp()
        back[:3, 3] -= a * 0.08  # back off against the approach (up, for a top-down grasp)
        self._go("retreat", back)
        return None

    def update(self) -> Status:
        r, now = self.ctx.robot, self.ctx.robot.sim_time
        try:
            moving = self.phase in ("lift", "above", "pregrasp", "approach", "retreat")
            if moving and not r.motion_done() and now - self.t_phase > self.limit_s:
                err = float(np.linalg.norm(r.tcp()[:3, 3] - self.T_goal[:3, 3]))
                near = self.SETTLED_M.get(self.phase, 0.0)
                if err < near and _turn_rad(r.tcp(), self.T_goal) < np.radians(4.0):
                    self._next_leg()  # there but still settling, or held a little short by the object: go on
                    return Status.RUNNING
                why = f"{self.phase} not reached in {self.limit_s:.1f} s (TCP {err * 100:.1f} cm off)"
                self.ctx.event(self.step, why, "WARN")
                r.hold()
                out = self._blocked(why)
                if out is not None:
                    return out
            elif self.phase == "open" and now - self.t_phase > self.limit_s:
                self._next_leg()
            elif self.phase in ("lift", "above", "pregrasp", "approach") and r.motion_done():
                self._next_leg()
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
                    return self.fail(f"grasp missed after a regrasp (finger gap {w * 1000:.0f} mm)")
                self._blocked(f"missed (gap {w * 1000:.0f} mm)")
            elif self.phase == "retreat" and r.motion_done():
                self._start()
        except Exception as e:  # Unreachable and friends: report, never crash the tree
            return self.fail(f"{self.phase}: {e}")
        self.feedback_message = self.phase
        return Status.RUNNING


def _turn_rad(A: np.ndarray, B: np.ndarray) -> float:
    """The rotation angle (rad) between two poses' orientations (T_world_ee)."""
    c = (float(np.trace(A[:3, :3].T @ B[:3, :3])) - 1.0) / 2.0
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


class GraspLost(StepBehaviour):
    """Recovery gate: SUCCESS (go and regrasp) only when the step failed because the hand is empty."""

    def __init__(self, ctx: SkillContext, state: StepState, object_id: str) -> None:
        super().__init__("Grasp lost?", ctx, state, writes=("/held", "/held_model"))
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
