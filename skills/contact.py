"""`PreContact`: the closed hand to an op's pre-contact pose, for the ops that touch without grasping.

The paper's grasp affordance gives a "feasible pre-contact grasp pose" before the motion affordance
takes over; for push and press the analogue is where the closed hand waits before the stroke, which
each op plans from the grounded target points and its parameters (`FlowOp.precontact_pose`: push
behind the target, press above it). The stroke itself comes from the flow predictor.
Frames: world; poses are T_world_ee (TCP, z down).
"""
from __future__ import annotations

from typing import Callable

import numpy as np
from py_trees.common import Status

from bridgeact.grounding.base import GroundingError, Region
from bridgeact.skills.approach import phase_limit_s
from bridgeact.skills.behaviours import StepBehaviour
from bridgeact.skills.context import SkillContext
from bridgeact.skills.poses import flip
from bridgeact.skills.state import StepState

HOVER_M = 0.06  # the hand comes down onto the pre-contact pose from this far above it
V_LIN_M_S = 0.35  # the controller's TCP speed at speed 1 (m/s, runtime.control.Limits.v_lin): each move's time limit


class PreContact(StepBehaviour):
    """Move the closed hand to the op's pre-contact pose (`pose(target points (N, 3))` → T_world_ee).

    hover (6 cm above the pose) → re-observe the target (it may have been moved since it was grounded:
    re-plan the pose and update the step's `target_region`) → descend onto the pose → the step's `T_pre`.
    A move not finished within its sim-time limit (the arm blocked or unable to track) fails the step.
    """

    moves_arm = True

    def __init__(self, ctx: SkillContext, state: StepState, pose: Callable[[np.ndarray], np.ndarray]) -> None:
        super().__init__("Pre-contact pose", ctx, state)
        self.pose = pose

    def initialise(self) -> None:
        self.error: str | None = None
        self.phase = "hover"
        self.t_move, self.limit_s = self.ctx.robot.sim_time, float("inf")
        try:
            self.ctx.robot.set_gripper(0.0)
            self._hover(self.state.target_region.points)
        except Exception as e:  # noqa: BLE001 - unreachable: fail the step with the reason
            self.error = str(e)

    def _hover(self, target: np.ndarray) -> None:
        """Plan the pre-contact pose T on the target points and go to HOVER_M above it; the closed hand is
        symmetric about its approach axis, so where the arm cannot reach the pose or its hover within its
        joint limits, the same pose turned 180° about that axis."""
        self.T = self.pose(target)
        hover = self.T.copy()
        hover[2, 3] += HOVER_M
        r = self.ctx.robot
        if not r.reachable_chain([hover, self.T]) and r.reachable_chain([flip(hover), flip(self.T)]):
            self.T, hover = flip(self.T), flip(hover)
        self._move(hover, 0.8)
        self.feedback_message = "to " + ", ".join(f"{v:.3f}" for v in self.T[:3, 3])

    def _descend(self) -> None:
        self.phase = "descend"
        self._move(self.T, 0.4)  # straight down onto the pre-contact pose

    def _move(self, T: np.ndarray, speed: float) -> None:
        """Command the move to T (T_world_ee) and its sim-time limit (a move the arm cannot finish fails)."""
        r = self.ctx.robot
        # twice a straight move's limit: the wrist may turn a long way on the way (a flipped pose)
        self.limit_s = 2.0 * phase_limit_s(float(np.linalg.norm(T[:3, 3] - r.commanded_tcp()[:3, 3])), speed, V_LIN_M_S)
        self.t_move, self.goal = r.sim_time, T
        r.move_to(T, speed=speed)

    def _reobserve(self) -> None:
        """Fresh look from the hover pose; a moved target re-plans the pose (one recovery)."""
        old: Region = self.state.target_region
        try:
            region = self.ctx.grounder.ground(self.ctx.robot.observe(), old.object_id, self.ctx.text(old.object_id))
        except GroundingError:
            return  # hidden by the arm or the fault: keep the first look
        moved = float(np.linalg.norm(region.centroid[:2] - old.centroid[:2]))
        if moved > 0.01:
            self.ctx.recover(self.step, f"`{old.object_id}` moved {moved * 100:.1f} cm since it was grounded; "
                                        "re-planned the pre-contact pose")
            self.state.target_region = region
            self.ctx.memory[(old.object_id, None)] = (region, self.ctx.robot.sim_time)
            self._hover(region.points)
            self.phase = "hover2"
            return
        self._descend()

    def update(self) -> Status:
        try:
            if self.error is None and self.ctx.robot.motion_done():
                if self.phase == "hover":
                    self._reobserve()
                elif self.phase == "hover2":
                    self._descend()
        except Exception as e:  # noqa: BLE001 - unreachable re-planned pose
            self.error = str(e)
        r = self.ctx.robot
        if self.error is None and not r.motion_done() and r.sim_time - self.t_move > self.limit_s:
            off = float(np.linalg.norm(r.tcp()[:3, 3] - self.goal[:3, 3]))
            self.error = f"{self.phase} not reached in {self.limit_s:.1f} s (TCP {off * 100:.1f} cm off)"
        if self.error is not None:
            self.feedback_message = f"pre-contact pose: {self.error}"
            self.ctx.event(self.step, self.feedback_message, "WARN")
            return Status.FAILURE
        if self.phase != "descend" or not self.ctx.robot.motion_done():
            return Status.RUNNING
        self.state.T_pre = self.ctx.robot.tcp()
        return Status.SUCCESS
