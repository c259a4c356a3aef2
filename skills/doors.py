"""Open and close: the ops on an articulated object held by its handle (`ArticulatedOp`) — a drawer
slides, a hinged door (cabinet, oven) turns about its hinge.

A hinged door's hinge and opening angle are estimated at the step's first prediction from the grounded
object (`ArticulatedOp.flow_context` → the step's `door`), followed since by the held hand's turn; the
constraint keeps the hand on the door's arc, the post-condition reads the angle. A bottom-hinged door
(oven) is pulled by its handle only to `BOTTOM_PULL_FRACTION` of its range (a top-down grasp on its bar
cannot follow further), let go (`Release`), then `PushDoorDown` pushes it the rest of the way with the
closed fingertips on its inner face near the top edge, along its arc about the hinge. Everything comes
from grounded points, the hand's own TCP and the step's params. Frames: world, metres; T_world_ee.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
from py_trees.common import Status
from scipy.spatial.transform import Rotation

from bridgeact.geometry.articulation import (ARC_STEP_RAD, BOTTOM_PULL_FRACTION, DOOR_RANGE_RAD, MAX_TURN_RAD, Door,
                                             door_angle_now, door_state, door_top_edge, door_turn, is_hinged, opening_sign,
                                             push_contact, push_keypoints, turned_pose)
from bridgeact.grounding.base import GroundingError, Region
from bridgeact.skills.approach import phase_limit_s
from bridgeact.skills.behaviours import StepBehaviour, observe_region
from bridgeact.skills.constraints import Constraint, DoorArc, about_hinge, slide_in_plane
from bridgeact.skills.context import SkillContext
from bridgeact.skills.grasp import HANDLE_OPEN_M, handle_bar
from bridgeact.skills.plugin import Behaviour, FlowOp, PostCondition
from bridgeact.skills.poses import rotated_about
from bridgeact.skills.release import Release
from bridgeact.skills.slide import SlideAlong, seen_slide
from bridgeact.skills.state import StepState
from bridgeact.skills.travel import moved_hand
from bridgeact.spec import Step
from bridgeact.spec.ops import DRAWER_TRAVEL_M


class ArticulatedOp(FlowOp):
    """open (`sign` +1) / close (−1) of a door or drawer held by its handle."""

    sign = 1.0
    follows_arc = True

    def hinged(self, ctx: SkillContext, step: Step) -> bool:
        return is_hinged(ctx.text(step.target))

    def flow_context(self, ctx: SkillContext, state: StepState, step: Step, target: Region,
                     tool_pts: np.ndarray) -> dict[str, Any]:
        """A hinged door: its hinge as first seen this run of the step, the angle since followed by the
        hand's turn (the keypoint baseline plans the arc from them)."""
        if not self.hinged(ctx, step):
            return {}
        door = state.door
        if door is None or state.door_t != state.run_t0:  # a retry re-estimates the door
            handle = tool_pts.mean(axis=0)
            seen = door_state(target.points, handle)
            if seen is None:
                return {}
            door = Door(seen[0], seen[1], opening_sign(handle, seen[0]), ctx.robot.tcp()[:3, :3].copy())
            state.door, state.door_t = door, state.run_t0
        return {"hinge": door.hinge, "door_angle": door_angle_now(door, ctx.robot.tcp()[:3, :3])}

    def constraint(self, ctx: SkillContext, state: StepState, step: Step) -> Constraint | None:
        if ctx.objects[step.target].type == "drawer":  # a held drawer slides (on its seen line: `aim`)
            if self.value(step, "aim") == "joint":
                return SlideAlong(seen_slide(ctx, state, step), self.sign, DRAWER_TRAVEL_M)
            return slide_in_plane
        if self.hinged(ctx, step):
            if self.value(step, "aim") == "joint":
                frac = float(self.value(step, "fraction"))
                return DoorArcStride(lambda: state.door, MAX_TURN_RAD, self.sign > 0, frac)
            return DoorArc(lambda: state.door, MAX_TURN_RAD)
        return None

    def post_condition(self, ctx: SkillContext, state: StepState, step: Step) -> PostCondition:
        if self.hinged(ctx, step):
            return lambda: door_check(ctx, state, step, self.sign, self.value(step, "fraction"))
        read = seen_slide(ctx, state, step)

        def drawer_check() -> str | None:
            seen = read() if self.value(step, "aim") == "joint" else None
            return moved_hand(ctx, state, step, self.sign, DRAWER_TRAVEL_M, None if seen is None else seen[0])
        return drawer_check

    def ending(self, ctx: SkillContext, state: StepState, step: Step) -> list[Behaviour]:
        door = self.hinged(ctx, step)  # off a door's handle bar along the hand's axis, no wider than it came in
        return [Release(ctx, state, along_tool=door, open_m=HANDLE_OPEN_M if door else 0.08)]

    def handle_grasp_score(self, ctx: SkillContext, step: Step, handle: Region, obs) -> Callable[[np.ndarray], float] | None:
        """A hinged door about to be opened / closed: T_world_ee → 2 × the share of the door's coming turn
        (about the hinge seen in the object's points) the arm can follow."""
        if not is_hinged(ctx.text(handle.object_id)):
            return None
        try:
            pts = ctx.grounder.ground(obs, handle.object_id, ctx.text(handle.object_id)).points
        except GroundingError:
            return None
        seen = door_state(pts, bar_centre(handle))
        if seen is None:
            return None
        hinge, angle = seen
        opening, frac = self.sign > 0, self.value(step, "fraction")
        turn = max(((frac + 0.02) * DOOR_RANGE_RAD - angle) if opening else angle, np.radians(10.0))
        n = int(np.ceil(turn / ARC_STEP_RAD))  # the IK follows the arc in the flow's small steps
        ks = (n // 4, n // 2, 3 * n // 4, n)

        def score(T: np.ndarray) -> float:
            poses = [turned_pose(T, hinge, turn * k / n, opening) for k in range(1, n + 1)]
            ok = next((k for k in reversed(ks) if k and ctx.robot.reachable_chain([T] + poses[:k])), 0)
            return 2.0 * ok / n
        return score


DOOR_STRIDE_RAD = np.radians(8.0)  # the least turn one prediction asks with `aim: joint` (the flow may ask more)


@dataclass(frozen=True)
class DoorArcStride:
    """`aim: joint` on a hinged door: each prediction's waypoints on the door's arc about the hinge the
    step estimated (`read_door()` → its `Door`, None: the waypoints kept), turned the flow's way as far as
    the flow turns it, at least `DOOR_STRIDE_RAD` toward the op's goal (less when less is left: the
    angle seen at the step's start followed by the hand's turn, against `door_turn`'s goal) and at most
    `max_turn_rad`, ramped over the waypoints."""

    read_door: Callable[[], "Door | None"]
    max_turn_rad: float
    opening: bool  # open (True) or close
    fraction: float
    is_arc = True  # FollowWaypoints IK-checks only an arc's first via point

    def __call__(self, waypoints: list[np.ndarray], T0: np.ndarray) -> list[np.ndarray]:
        door = self.read_door()
        if door is None or not waypoints:
            return waypoints
        h = door.hinge
        point, axis = np.asarray(h.point, float), np.asarray(h.axis, float)
        flow = about_hinge(waypoints[-1:], T0, point, axis, self.max_turn_rad)[0]
        way = door.sign if self.opening else -door.sign  # the turn's sense about the axis toward the goal
        phi = float(Rotation.from_matrix(flow[:3, :3] @ T0[:3, :3].T).as_rotvec() @ axis) * way
        frac = min(self.fraction, BOTTOM_PULL_FRACTION) if self.opening and h.kind == "bottom" else self.fraction
        left = door_turn("open" if self.opening else "close", frac, door_angle_now(door, T0[:3, :3]))
        turn = float(np.clip(phi, min(DOOR_STRIDE_RAD, left), self.max_turn_rad))
        n = len(waypoints)
        return [rotated_about(T0, axis, way * turn * (k + 1) / n, point) for k in range(n)]


def bar_centre(handle: Region) -> np.ndarray:
    """The grounded handle's bar centre (3,) (`handle_bar`: the region may take in the door behind it)."""
    c = handle.points.mean(axis=0)
    f = handle.info.get("facing")
    u = np.array([-c[0], -c[1], 0.0]) if f is None else np.array([f[0], f[1], 0.0])
    return handle_bar(handle.points, u / max(float(np.linalg.norm(u)), 1e-6))[0].mean(axis=0)


def door_check(ctx: SkillContext, state: StepState, step: Step, sign: float, fraction: float) -> str | None:
    """A hinged door's opening angle, seen in the object's points about the held handle (the TCP), against
    `fraction` of its range; a bottom-hinged door being opened is judged against what the pull reaches
    (the push does the rest)."""
    if ctx.robot.gripper_width() < 0.003:
        return f"lost the {step.target} handle"
    door = state.door
    if door is None:  # no hinge from the flow's first prediction: look now
        try:
            pts = observe_region(ctx, step.target).points
        except GroundingError as e:
            return str(e)
        seen = door_state(pts, ctx.robot.tcp()[:3, 3])
        if seen is None:
            return f"no door plane seen behind the {step.target} handle"
        angle = float(np.degrees(seen[1]))
    else:  # the angle first seen, followed since by the held hand's turn about the hinge
        angle = float(np.degrees(door_angle_now(door, ctx.robot.tcp()[:3, :3])))
    if sign > 0 and door is not None and door.hinge.kind == "bottom":
        fraction = min(fraction, BOTTOM_PULL_FRACTION)
    need = np.degrees(DOOR_RANGE_RAD) * (fraction - 0.03 if sign > 0 else fraction + 0.03)
    ok = angle >= need if sign > 0 else angle <= need
    return None if ok else f"door open {angle:.0f}°, need {'≥' if sign > 0 else '≤'} {need:.0f}°"


class PushDoorDown(StepBehaviour):
    """After `Release` of a bottom-hinged door pulled part open: close the hand, come down onto the
    door's inner face near its top edge, push it along its arc to `goal` (a fraction of its range), lift
    off and judge the angle from a fresh observation. SUCCESS at once for other doors / small fractions."""

    moves_arm = True

    V_LIN = 0.35  # m/s at speed 1 (runtime.control.Limits.v_lin)

    def __init__(self, ctx: SkillContext, state: StepState, object_id: str, goal: float, release: Release) -> None:
        super().__init__("Push door down", ctx, state)
        self.object_id, self.goal, self.release = object_id, goal, release

    def initialise(self) -> None:
        self.phase, self.waypoints, self.k = "start", [], -1

    def _plan(self) -> str | None:
        """→ None with self.waypoints (T_world_ee) planned, "" when nothing to push, else the reason."""
        door = self.state.door
        if door is None or door.hinge.kind != "bottom" or self.goal <= BOTTOM_PULL_FRACTION:
            return ""
        T_rel = self.release.T_released
        T_rel = self.ctx.robot.tcp() if T_rel is None else T_rel  # T_world_ee where the handle was let go
        self.handle, self.door = T_rel[:3, 3].copy(), door
        try:
            pts = observe_region(self.ctx, self.object_id).points
        except GroundingError as e:
            return str(e)
        seen = push_contact(pts, self.handle, door.hinge)
        if seen is None:
            return "no door top edge seen near the let-go handle"
        contact, face, angle = seen
        self.turn = (self.goal + 0.03) * DOOR_RANGE_RAD - angle
        if self.turn < np.radians(3.0):
            return ""
        kps = push_keypoints(contact, face, door.hinge, door.sign, self.turn)
        R0 = self.ctx.robot.tcp()[:3, :3]  # the hand of the handle grasp, else turned about its z

        def poses(R: np.ndarray) -> list[np.ndarray]:
            out = []
            for p in kps:
                T = np.eye(4)
                T[:3, :3], T[:3, 3] = R, p
                out.append(T)
            return out
        cands = [poses(R0 @ Rotation.from_rotvec([0.0, 0.0, q]).as_matrix()) for q in (0.0, np.pi / 2, -np.pi / 2, np.pi)]
        self.waypoints = next((c for c in cands if self.ctx.robot.reachable_chain(c)),
                              next((c for c in cands if self.ctx.robot.reachable_chain(c[:2])), cands[0]))
        self.ctx.event(self.step, f"push door down {np.degrees(self.turn):.0f}° from {np.degrees(angle):.0f}°, "
                                  f"contact at {', '.join(f'{v:.3f}' for v in contact)}")
        return None

    def _go(self, T: np.ndarray, speed: float, check: bool) -> None:
        r = self.ctx.robot
        self.limit_s = phase_limit_s(float(np.linalg.norm(T[:3, 3] - r.commanded_tcp()[:3, 3])), speed, self.V_LIN)
        self.t0 = r.sim_time
        r.move_to(T, speed, check=check)

    def _judge(self) -> str | None:
        """The door's angle from a fresh observation (the handle carried by the pushed turn)."""
        try:
            pts = observe_region(self.ctx, self.object_id).points
        except GroundingError as e:
            return str(e)
        h = self.door.hinge
        R = Rotation.from_rotvec(h.axis * self.door.sign * self.turn).as_matrix()
        seen = door_top_edge(pts, h, h.point + R @ (self.handle - h.point), window_rad=(-0.8, 0.4))
        if seen is None:
            return "no door top edge seen after the push"
        need = (self.goal - 0.03) * DOOR_RANGE_RAD
        return None if seen[2] >= need else \
            f"door open {np.degrees(seen[2]):.0f}° after the push, need ≥ {np.degrees(need):.0f}°"

    def update(self) -> Status:
        r = self.ctx.robot
        try:
            if self.phase == "start":
                reason = self._plan()
                if reason == "":
                    return Status.SUCCESS
                if reason is not None:
                    return self.fail(reason)
                r.set_gripper(0.0)
                self.phase, self.t0 = "close", r.sim_time
            elif self.phase == "close" and r.sim_time - self.t0 > 0.2:
                self.phase = "push"
            if self.phase == "push":
                return self._push()
            if self.phase == "lift" and (r.motion_done(tol_m=0.01) or r.sim_time - self.t0 > self.limit_s):
                reason = self._judge()
                return Status.SUCCESS if reason is None else self.fail(reason)
        except Exception as e:  # Unreachable and friends: report, never crash the tree
            return self.fail(f"{self.phase}: {e}")
        return Status.RUNNING

    def _push(self) -> Status:
        """The push phase: the next arc waypoint once the last is reached (or blocked), then lift off."""
        r = self.ctx.robot
        blocked = self.k >= 0 and r.sim_time - self.t0 > self.limit_s
        if self.k >= 0 and not r.motion_done(tol_m=0.01) and not blocked:
            return Status.RUNNING
        if blocked:  # the door holds the fingertips back: go on along the arc
            self.ctx.event(self.step, f"push waypoint {self.k + 1} not reached in {self.limit_s:.1f} s")
        self.k += 1
        if self.k < len(self.waypoints):
            speed = (0.8, 0.4)[self.k] if self.k < 2 else 0.3
            self._go(self.waypoints[self.k], speed, check=self.k == 0)
            return Status.RUNNING
        up = r.commanded_tcp()
        up[2, 3] += 0.08
        self._go(up, 0.6, check=False)
        self.phase = "lift"
        return Status.RUNNING
