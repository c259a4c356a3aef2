"""hang_on: hang the held mug by its handle ring on the target hook's peg and let go; judged by the ring
(from the grasp-time model at the TCP) at its rest on the peg or threaded past the stopper, then by the
mug seen hanging. Its aims keep the ring's hole along the peg (`heading`) and on the peg's line near it
(`aim`); its grasp is a rim grasp opposite the handle, so the turn onto the peg is a wrist yaw.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Callable

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from bridgeact.geometry.hang import (STOPPER_CLEAR_M, VIEW_KEY, along_peg, handle_shell, hang_keypoints, hook_points,
                                     mug_handle, peg_geometry, rest_point, threaded, threading_height, turn_to_peg)
from bridgeact.grounding.base import GroundingError, Region
from bridgeact.skills.behaviours import held_model_points, observe_region, seen_tool_and_target
from bridgeact.skills.constraints import Constraint, chained
from bridgeact.skills.context import SkillContext
from bridgeact.skills.grasp import GraspCandidate, chain_reach, grasp_pose
from bridgeact.skills.plugin import Behaviour, FlowOp, PostCondition
from bridgeact.skills.poses import Z_UP, rotated_about
from bridgeact.skills.release import Check, Release
from bridgeact.skills.state import StepState
from bridgeact.spec import Step
from bridgeact.spec.ops import AFFORDANCES, OpSpec

SPEC = OpSpec("hang_on", "o2o", ("hook",), tool_types=("mug", "cup", "basket"), holds="tool", releases=True,
              aliases=("hang-on", "hang"), params=AFFORDANCES["hang_on"],
              description="hang the held tool on the target hook's peg")
AT_REST_M = 0.012  # hung: the ring's hole within this of its rest on the peg (or threaded)
HUNG_M = 0.05  # hung: the mug's seen bottom stays above this after letting go


class HangOn(FlowOp):
    spec = SPEC
    reground_target = False  # a fixed hook: its peg as first seen (with the grasp's view)

    def record_start(self, ctx: SkillContext, state: StepState, step: Step) -> None:
        state.target_points = hook_points(ctx.memory, step.target, state.target_region.points)  # the peg

    def flow_context(self, ctx: SkillContext, state: StepState, step: Step, target: Region,
                     tool_pts: np.ndarray) -> dict[str, Any]:
        """The keypoint baseline reads the handle ring and the peg off the whole sets."""
        return {"tool_points": tool_pts, "target_points": hook_points(ctx.memory, target.object_id, target.points)}

    def constraint(self, ctx: SkillContext, state: StepState, step: Step) -> Constraint | None:
        """The ring's heading along the peg (`heading: peg`), its hole along the hang's path (`approach:
        peg`) and on the peg's line near it (`aim: peg`), the held mug against the hook seen at the step's
        start; None when all are the flow's."""
        mug, hook = seen_tool_and_target(ctx, state, step)
        parts = ([RingAlongPeg(mug, hook)] if self.value(step, "heading") != "flow" else []) + \
                ([RingAlongHang(mug, hook)] if self.value(step, "approach") != "flow" else []) + \
                ([RingOntoPeg(mug, hook)] if self.value(step, "aim") != "flow" else [])
        return chained(parts)

    def post_condition(self, ctx: SkillContext, state: StepState, step: Step) -> PostCondition:
        def on_peg() -> str | None:  # the ring's hole at its rest on the peg, or the peg through the ring past
            # the stopper (let go there, it drops onto the peg), from the held model at the TCP; hung: the Check
            mug = held_model_points(ctx.read("/held_model"), step.tool, ctx.robot.tcp())
            if mug is None:  # a grasp without the mug's points (no handle or peg seen when it was planned)
                return f"no held model of the {step.tool}: its handle ring cannot be placed on the peg"
            if state.target_points is None:
                return f"{step.target} not seen: no peg to hang on"
            H, P = mug_handle(mug), peg_geometry(state.target_points)
            d = float(np.linalg.norm(H.hole - rest_point(H, P)))
            why = threaded(H, P)
            if d < AT_REST_M or why is None:
                return None
            return f"handle ring {d * 100:.1f} cm from its rest on the peg, not threaded: {why}"
        return on_peg

    def ending(self, ctx: SkillContext, state: StepState, step: Step) -> list[Behaviour]:
        return [Release(ctx, state), Check(ctx, state, f"{step.tool} hangs on {step.target}", hung(ctx, state, step))]

    def tool_grasps_toward(self, ctx: SkillContext, obs, pts: np.ndarray, step: Step, target: Region) -> list | None:
        ctx.memory[(step.target, VIEW_KEY)] = (target, ctx.robot.sim_time)  # the hook seen with the arm at home
        return hang_grasps(pts, obs, target.points, ctx.robot.reachable_chain, ctx.robot.tcp()) or None


def hung(ctx: SkillContext, state: StepState, step: Step) -> PostCondition:
    """The mug, seen apart from the hook (a hanging mug touches it: one cluster), still off the table."""
    def check() -> str | None:
        try:
            pts = observe_region(ctx, step.tool).points
        except GroundingError as e:
            return str(e)
        hook = state.target_points
        if hook is not None:  # drop the hook's points
            d, _ = cKDTree(hook).query(pts, distance_upper_bound=0.01)
            if (~np.isfinite(d)).sum() < 10:
                return f"{step.tool} not seen apart from {step.target}"
            pts = pts[~np.isfinite(d)]
        bottom = float(np.percentile(pts[:, 2], 3))
        return None if bottom > HUNG_M else f"{step.tool} fell (bottom at {bottom:.3f} m)"
    return check


def _ring_and_peg(read_mug: Callable[[np.ndarray], np.ndarray | None], read_peg: Callable[[], np.ndarray | None],
                  T0: np.ndarray):
    """(the held mug's handle ring with the hand at T0, the seen hook's peg), or None when either is not seen
    (no mug model, no hook points, no rim or no peg in them)."""
    mug, hook = read_mug(T0), read_peg()
    if mug is None or hook is None:
        return None
    try:
        return mug_handle(mug), peg_geometry(hook)
    except ValueError:
        return None


@dataclass(frozen=True)
class RingAlongPeg:
    """hang_on: a peg threads a handle ring only with the ring's hole along it. Each waypoint is turned
    about the vertical through the ring's hole (where the flow put it) by the yaw that lays the hole's
    axis along the peg, ramped over the prediction's waypoints: the flow decides where the ring goes,
    the peg its heading. Both from the camera: `read_mug(T_world_ee)` → the held mug's points (N, 3)
    with the hand at that pose (the grasp-time model), `read_peg()` → the hook's points (M, 3); either
    None: the waypoints are kept."""
    relaxable = True  # FollowWaypoints drops it for a prediction the arm cannot follow

    read_mug: Callable[[np.ndarray], np.ndarray | None]
    read_peg: Callable[[], np.ndarray | None]
    max_turn_rad: float = np.radians(45.0)  # per prediction, either way

    def __call__(self, waypoints: list[np.ndarray], T0: np.ndarray) -> list[np.ndarray]:
        seen = _ring_and_peg(self.read_mug, self.read_peg, T0)
        if seen is None or not waypoints:
            return waypoints
        H, P = seen
        out, n = [], len(waypoints)
        for k, W in enumerate(waypoints):
            M = W @ np.linalg.inv(T0)  # T0 → W, world frame
            hole = M[:3, :3] @ H.hole + M[:3, 3]
            d = M[:3, :3] @ H.direction
            d[2] = 0.0
            if np.linalg.norm(d) < 1e-6:  # the mug tipped on its side: no heading to set
                out.append(W)
                continue
            yaw = float(np.clip(turn_to_peg(d / np.linalg.norm(d), P.direction), -self.max_turn_rad,
                                self.max_turn_rad))
            out.append(rotated_about(W, Z_UP, yaw * (k + 1) / n, hole))
        return out


@dataclass(frozen=True)
class RingOntoPeg:
    """hang_on: near the peg, the ring's hole is held on the line it slides along. A waypoint whose hole
    (with the hand there) is in the capture zone — between the post and `reach_m` beyond the tip, within
    `capture_m` of the peg's axis across and of the threading height — is shifted so the hole lies on
    the peg's axis horizontally and, until it is past the tip's stopper, at threading height (past it:
    between its rest and threading height); ramped over the prediction, at most `max_shift_m`. The
    flow decides how far along the peg the ring goes and when; the peg where across it. Camera only,
    as `RingAlongPeg` (compose after it: its turn keeps the hole where it is)."""
    relaxable = True  # FollowWaypoints drops it for a prediction the arm cannot follow

    read_mug: Callable[[np.ndarray], np.ndarray | None]
    read_peg: Callable[[], np.ndarray | None]
    reach_m: float = 0.06
    capture_m: float = 0.04
    max_shift_m: float = 0.03  # per prediction

    def __call__(self, waypoints: list[np.ndarray], T0: np.ndarray) -> list[np.ndarray]:
        seen = _ring_and_peg(self.read_mug, self.read_peg, T0)
        if seen is None or not waypoints:
            return waypoints
        H, P = seen
        L = float(np.linalg.norm(P.tip - P.root))
        z_in, z_rest = threading_height(P), float(rest_point(H, P)[2])
        out, n = [], len(waypoints)
        for k, W in enumerate(waypoints):
            M = W @ np.linalg.inv(T0)  # T0 → W, world frame
            hole = M[:3, :3] @ H.hole + M[:3, 3]
            s, lat = along_peg(hole, P)
            if not -L < s < self.reach_m or lat > self.capture_m or abs(hole[2] - z_in) > self.capture_m:
                out.append(W)
                continue
            goal = P.tip + P.direction * s  # on the peg's axis line, as far along as the flow took it
            goal[2] = z_in if s > -STOPPER_CLEAR_M else float(np.clip(hole[2], z_rest, z_in))
            d = goal - hole
            d *= min(1.0, self.max_shift_m / max(float(np.linalg.norm(d)), 1e-9)) * (k + 1) / n
            V = W.copy()
            V[:3, 3] += d
            out.append(V)
        return out


@dataclass(frozen=True)
class RingAlongHang:
    """hang_on: the ring's hole goes along the hang's path (`hang_keypoints`: from far, up over the
    stopper, over the point 4 cm beyond the tip and down to threading height; lined up in front of the
    tip, along the peg past the stopper and down onto its rest), at least `stride_m` along it per
    prediction (ramped over its waypoints), or as far as the flow carries it where that is farther (the
    path's point nearest each waypoint's hole); each waypoint is shifted so its hole lies on the path. The learned flow's carry
    is that of its demonstrations' hook, wherever this one is; the flow decides the pace beyond the stride.
    Camera only, as `RingAlongPeg` (compose after it: its turn keeps the hole where it is); either not
    seen: the waypoints are kept."""
    relaxable = True  # FollowWaypoints drops it for a prediction the arm cannot follow

    read_mug: Callable[[np.ndarray], np.ndarray | None]
    read_peg: Callable[[], np.ndarray | None]
    stride_m: float = 0.08

    def __call__(self, waypoints: list[np.ndarray], T0: np.ndarray) -> list[np.ndarray]:
        seen = _ring_and_peg(self.read_mug, self.read_peg, T0)
        if seen is None or not waypoints:
            return waypoints
        H, P = seen
        path = np.array([H.hole, *hang_path(H, P)])  # (K, 3) hole positions, world
        seg = np.diff(path, axis=0)
        lens = np.linalg.norm(seg, axis=1)
        total = float(lens.sum())
        if total < 1e-4:  # at the rest already
            return waypoints

        def hole_at(W: np.ndarray) -> np.ndarray:  # the hole with the hand at W
            M = W @ np.linalg.inv(T0)  # T0 → W, world frame
            return M[:3, :3] @ H.hole + M[:3, 3]

        def on_path(a: float) -> np.ndarray:  # the point `a` metres along the path
            for p, v, n in zip(path[:-1], seg, lens):
                if a <= n:
                    return p + v * a / max(n, 1e-9)
                a -= n
            return path[-1]

        def along(x: np.ndarray) -> float:  # how far along the path its point nearest x lies
            t = np.clip(np.einsum("ij,ij->i", x - path[:-1], seg) / np.maximum(lens, 1e-9) ** 2, 0.0, 1.0)
            near = path[:-1] + seg * t[:, None]
            i = int(np.argmin(np.linalg.norm(near - x, axis=1)))
            return float(lens[:i].sum() + t[i] * lens[i])

        out, n, a = [], len(waypoints), 0.0
        for k, W in enumerate(waypoints):
            hole = hole_at(W)
            a = min(total, max(a, self.stride_m * (k + 1) / n, along(hole)))  # never back along the path
            V = W.copy()
            V[:3, 3] += on_path(a) - hole
            out.append(V)
        return out


def hang_path(H, P, reach_m: float = 0.08, capture_m: float = 0.04) -> list[np.ndarray]:
    """The hole's goals (3,) from where it is (handle ring `H`) to its rest on peg `P`: the hang's next leg
    (`hang_keypoints`), except in front of the tip near threading height (from the tip to `reach_m` beyond,
    within `capture_m` of the axis across and in height) but not yet lined up, where `hang_keypoints`
    would lift it over the stopper again: there it lines up 4 cm beyond the tip first, then slides in."""
    legs = [g for g, _ in hang_keypoints(H, P)]
    s, lat = along_peg(H.hole, P)
    z_in = threading_height(P)
    if not 0.0 < s < reach_m or lat > capture_m or abs(H.hole[2] - z_in) > capture_m:
        return legs
    if float(np.linalg.norm(legs[-1] - rest_point(H, P))) < 1e-9:  # lined up already: the slide leg
        return legs
    start = P.tip + P.direction * 0.04
    start[2] = z_in
    rest = rest_point(H, P)
    return [start, np.array([rest[0], rest[1], z_in]), rest]


def hang_motion(T: np.ndarray, H, P) -> list[np.ndarray]:
    """T_world_ee of a hand holding the mug (handle ring `H`, at T) along both legs of the hang on peg `P`."""
    out = []
    for _ in range(2):  # approach leg, then the threading leg from where the approach ends
        legs = hang_keypoints(H, P)
        for g, yaw in legs:
            out.append(rotated_about(T, np.array([0.0, 0.0, 1.0]), yaw, H.hole))
            out[-1][:3, 3] += g - H.hole
        g, yaw = legs[-1]
        R = Rotation.from_rotvec([0.0, 0.0, yaw]).as_matrix()
        T, H = out[-1], replace(H, hole=g, direction=R @ H.direction)
    return out


def hang_grasps(mug: np.ndarray, obs, hook: np.ndarray, reachable_chain: Callable[[list[np.ndarray]], bool],
                T_now: np.ndarray | None = None) -> list[GraspCandidate]:
    """Rim grasps on a mug (N, 3) for hanging it by its handle on the `hook` (M, 3), best first.

    Top-down, closing across the wall at the rim opposite the handle (±20°, ±40°), so the turn
    that lays the ring's hole along the peg is a wrist yaw; each candidate carries the mug's
    points with its handle (camera points outside the rim: the grounded region often leaves
    the thin handle out) and must reach the grasp and the hang's poses in turn.
    """
    try:
        P = peg_geometry(hook)
    except (ValueError, IndexError):
        return []
    valid = np.isfinite(obs.depth) & (obs.depth > 0)
    if obs.self_mask is not None:
        valid &= ~obs.self_mask
    shell = handle_shell(mug, obs.points(valid)[0])
    if len(shell) == 0:  # no handle seen: nothing to hang by (the generic grasps take over)
        return []
    model = np.concatenate([mug, shell]).astype(np.float32)
    H = mug_handle(model, obs.T_world_cam[:3, 3])
    z = max(H.top - 0.02, 0.015)
    out = []
    for k, off in enumerate((0.0, 20.0, -20.0, 40.0, -40.0)):
        d = Rotation.from_euler("z", 180.0 + off, degrees=True).apply(H.direction)  # radial, outward
        pos = np.array([H.centre[0] + d[0] * (H.r_rim - 0.003), H.centre[1] + d[1] * (H.r_rim - 0.003), z])
        yaw = float(np.arctan2(-d[0], d[1]))  # TCP y (closing) radial, as in sample_rim_grasps
        yaw = (yaw + np.pi / 2) % np.pi - np.pi / 2
        T = grasp_pose(pos, yaw)
        g = GraspCandidate(T, 0.006, 0.0, yaw, object_points=model, open_m=0.04)
        lift = T.copy()
        lift[2, 3] += 0.05
        n = chain_reach(g, [lift, *hang_motion(T, H, P)], reachable_chain, T_now)
        if n < 3:  # the grasp itself is out of reach
            continue
        g.score = n - 0.1 * k
        out.append(g)
    out.sort(key=lambda g: -g.score)
    return out


PLUGIN = HangOn()
