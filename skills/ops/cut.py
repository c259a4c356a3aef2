"""cut: the held knife comes down through the target fruit in a stroke; judged at every waypoint the
stroke reached by the blade's lowest point (the grasp-time model at the TCP) against the fruit's seen
height above its support plane, and the edge within the fruit's footprint. Its aim brings the blade
down through the seen fruit's centre (`aim: target`); its grasp is top-down across the knife's handle,
carrying the knife's points (handle and blade) so the hand knows where its blade is.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.spatial import cKDTree

from bridgeact.geometry.shapes import footprint, knife_parts
from bridgeact.grounding.rgbd import support_plane
from bridgeact.skills.behaviours import held_model_points, seen_tool_and_target
from bridgeact.skills.constraints import Constraint, chained
from bridgeact.skills.context import SkillContext
from bridgeact.skills.grasp import GraspCandidate
from bridgeact.skills.plugin import Behaviour, FlowOp, PostCondition
from bridgeact.skills.poses import frame
from bridgeact.skills.release import Retreat
from bridgeact.skills.state import StepState
from bridgeact.spec import Step
from bridgeact.spec.ops import AFFORDANCES, OpSpec

SPEC = OpSpec("cut", "o2o", ("fruit",), tool_types=("knife",), holds="tool", params=AFFORDANCES["cut"],
              description="cut the target with the held blade in a downward stroke")
Reach = Callable[[np.ndarray], bool]

# A cut goes through: the knife's lowest point must come below this fraction of the fruit's seen height
# above its support plane (the simulator splits a fruit once the edge has passed 75 % of its height; the
# fruit's lowest *seen* point, 1–2 cm up the side a camera looks down on, let strokes that stopped at
# 55–70 % pass)
CUT_THROUGH = 0.8


class Cut(FlowOp):
    spec = SPEC
    reground_target = False  # the fruit as first seen: the arm and the knife hide it during the stroke

    def record_start(self, ctx: SkillContext, state: StepState, step: Step) -> None:
        tgt = state.target_region  # the support plane under the fruit: how deep "through" is
        state.support_z = None if state.obs is None else support_z(state.obs, tgt.centroid[:2])
        state.target_points = tgt.points  # the fruit as first seen: the blade's aim

    def constraint(self, ctx: SkillContext, state: StepState, step: Step) -> Constraint | None:
        """The blade over the seen fruit's centre (`aim: target`), then down through it (`stroke:
        through`); None when both are the flow's."""
        knife, fruit = seen_tool_and_target(ctx, state, step)

        def floor() -> float | None:  # the support plane under the fruit, else its lowest seen point
            return state.support_z if state.support_z is not None else \
                (state.target_bottom if state.target_points is not None else None)
        parts = ([BladeThroughTarget(knife, fruit)] if self.value(step, "aim") != "flow" else []) + \
                ([StrokeThrough(knife, fruit, floor)] if self.value(step, "stroke") != "flow" else [])
        return chained(parts)

    def post_condition(self, ctx: SkillContext, state: StepState, step: Step) -> PostCondition:
        def cut_at(T: np.ndarray) -> str | None:
            """The held knife's lowest point (its model from the grasp), else the TCP, with the hand at T."""
            knife = held_model_points(ctx.read("/held_model"), step.tool, T)
            z = float(T[2, 3] if knife is None else knife[:, 2].min())
            if state.support_z is None:  # no support plane seen: the fruit's lowest seen point
                need = state.target_bottom + 0.012
            else:
                need = state.support_z + (1.0 - CUT_THROUGH) * (state.target_top - state.support_z)
            if z > need:
                return f"blade at {z:.3f} m, need ≤ {need:.3f} m"
            if knife is not None:  # low, and through the fruit: the edge's low points within its footprint
                edge = knife[knife[:, 2] <= z + 0.01, :2]
                off = float(np.linalg.norm(edge - state.target0[:2], axis=1).min())
                if off > state.target_radius:
                    return (f"blade down beside the {step.target}: {off * 100:.1f} cm from its centre "
                            f"(radius {state.target_radius * 100:.1f} cm)")
            return None

        def stroke() -> str | None:  # a stroke, not a state: did the blade pass low through the fruit anywhere
            if any(cut_at(T) is None for T in state.tcp_reached):
                return None
            return cut_at(ctx.robot.tcp())
        return stroke

    def ending(self, ctx: SkillContext, state: StepState, step: Step) -> list[Behaviour]:
        return [Retreat(ctx, state, 0.08, upright=False)]

    def tool_grasps(self, ctx: SkillContext, obs, pts: np.ndarray, step: Step) -> list | None:
        return knife_grasps(knife_points(pts, obs), ctx.robot.reachable)


def support_z(obs, xy: np.ndarray) -> float | None:
    """Height of the observation's support plane (the table, RANSAC over the depth points) below xy."""
    pts, _ = obs.points(stride=2)
    if len(pts) < 100:
        return None
    n, d0 = support_plane(pts)
    if abs(n[2]) < 0.9:  # not a table-like plane
        return None
    return float(-(n[0] * xy[0] + n[1] * xy[1] + d0) / n[2])


@dataclass(frozen=True)
class BladeThroughTarget:
    """cut: the blade comes down through the seen fruit's centre, from above it. Each waypoint is shifted
    horizontally across the blade (along its plane's normal) by the seen centre's offset from the blade's
    plane with the hand there, and along the blade only as far as keeps that centre within `span`
    (fractions of the seen blade from its heel: the handle does not come down on the fruit, the tip is not
    cut with); ramped over the prediction's waypoints, at most `max_shift_m`. A waypoint that leaves the
    blade beside the fruit (the shift still to go more than `over_frac` of the fruit's seen half width: a
    fruit farther than the flow carried it, or the ramp's early waypoints) is raised until the blade's
    lowest point clears the fruit's seen top by `clear_m`, and the first waypoint over the centre after one
    so raised (or after a start beside it and that low) is preceded by the same pose raised so: the edge
    comes onto the fruit from above and strokes down through it, never in from the side below its top (the
    fruit is not split so). The flow decides the stroke (where along the blade within the span, how deep,
    when it stops), the fruit where across it the blade comes down. Both from the camera:
    `read_knife(T_world_ee)` → the held knife's points (N, 3) with the hand at that pose (the grasp-time
    model), `read_target()` → the fruit's points (M, 3) at the step's start; either None: the waypoints are
    kept."""
    relaxable = True  # FollowWaypoints drops it for a prediction the arm cannot follow

    read_knife: Callable[[np.ndarray], np.ndarray | None]
    read_target: Callable[[], np.ndarray | None]
    span: tuple[float, float] = (0.3, 0.8)
    max_shift_m: float = 0.05  # per prediction, either way
    over_frac: float = 0.5  # over the fruit: within this fraction of its seen half width of the centre
    clear_m: float = 0.01

    def __call__(self, waypoints: list[np.ndarray], T0: np.ndarray) -> list[np.ndarray]:
        knife, fruit = self.read_knife(T0), self.read_target()
        if knife is None or fruit is None or not waypoints or len(knife) < 10 or len(fruit) < 5:
            return waypoints
        u0, hc, blade = knife_parts(knife)  # u0 (3,): the blade's horizontal axis, world frame at T0
        if blade.sum() < 3:  # no blade seen: nothing to aim with
            return waypoints
        bs = (knife[blade, :2] - hc[:2]) @ u0[:2]  # the seen blade along its axis, from the handle's middle
        heel0 = np.array([*(hc[:2] + u0[:2] * bs.min()), 0.0])
        length = float(np.ptp(bs))
        p0 = knife[blade].mean(0)  # a point of the blade's plane
        centre, half_w = footprint(fruit)  # (2,) xy, as the keypoint flow aims; half its narrower extent
        band = self.over_frac * half_w  # the blade is over the fruit within this of its centre
        top = float(np.percentile(fruit[:, 2], 95)) + self.clear_m

        def offset(M: np.ndarray) -> np.ndarray:
            """(2,) the shift that brings the blade over the centre with the hand moved by M (world, T0 → W)."""
            u = (M[:3, :3] @ u0)[:2]
            u /= max(float(np.linalg.norm(u)), 1e-9)
            nk = np.array([-u[1], u[0]])  # the blade plane's horizontal normal
            across = float((centre - (M[:3, :3] @ p0 + M[:3, 3])[:2]) @ nk)
            a = float((centre - (M[:3, :3] @ heel0 + M[:3, 3])[:2]) @ u)  # the centre along the blade
            return across * nk + (a - float(np.clip(a, self.span[0] * length, self.span[1] * length))) * u

        out, n = [], len(waypoints)
        # was the pose before beside the fruit below the clear height (the flow's; this raises it)?
        lifted_before = float(np.linalg.norm(offset(np.eye(4)))) > band and _lowest(knife, np.eye(4)) < top
        for k, W in enumerate(waypoints):
            M = W @ np.linalg.inv(T0)  # T0 → W, world frame
            full = offset(M)
            d = full * min(1.0, self.max_shift_m / max(float(np.linalg.norm(full)), 1e-9)) * (k + 1) / n
            V = W.copy()
            V[:2, 3] += d
            over = float(np.linalg.norm(full - d)) <= band  # the blade over the fruit at this waypoint
            low = top - _lowest(knife, V @ np.linalg.inv(T0))  # how far the blade is below the clear height
            if not over and low > 0:
                V[2, 3] += low
            elif over and lifted_before and low > 0:  # onto the fruit from above, then down
                A = V.copy()
                A[2, 3] += low
                out.append(A)
            lifted_before = not over and low > 0
            out.append(V)
        return out


@dataclass(frozen=True)
class StrokeThrough:
    """cut: over the fruit, the stroke goes through it. A prediction whose last waypoint has the blade's
    edge (its points within 1 cm of its lowest) over the seen fruit (some within `over_m` of a seen
    fruit point, top view), whose hand moves at most `settle_m` across (the flow's stroke, not its
    carry: an edge pressed down while it still slides does not split the fruit), but the edge above the cut-through height (`depth_frac` of the fruit's seen height above `read_floor()`,
    the support plane) is lowered, ramped over the waypoints, so the edge ends at least `stride_m` lower
    than where the prediction starts, down to that height; never raised, and never below `floor_clear_m`
    over the floor. The flow decides where the stroke goes and when; the fruit how deep it must. Camera
    only, as `BladeThroughTarget` (compose after it), `read_floor()` → the support plane's height under
    the fruit (None: the waypoints are kept)."""
    relaxable = True  # FollowWaypoints drops it for a prediction the arm cannot follow

    read_knife: Callable[[np.ndarray], np.ndarray | None]
    read_target: Callable[[], np.ndarray | None]
    read_floor: Callable[[], float | None]
    depth_frac: float = 0.1  # below the post-condition's 1 - CUT_THROUGH = 0.2 of the height: a margin
    stride_m: float = 0.03
    floor_clear_m: float = 0.004
    over_m: float = 0.005  # over the fruit: some of the edge within this of a seen fruit point (top view)
    settle_m: float = 0.015  # the stroke, not a carry: the hand's horizontal travel over the prediction

    def __call__(self, waypoints: list[np.ndarray], T0: np.ndarray) -> list[np.ndarray]:
        knife, fruit, floor = self.read_knife(T0), self.read_target(), self.read_floor()
        if knife is None or fruit is None or floor is None or not waypoints or len(knife) < 10 or len(fruit) < 5:
            return waypoints
        top = float(np.percentile(fruit[:, 2], 95))
        goal = max(floor + self.depth_frac * (top - floor), floor + self.floor_clear_m)
        M = waypoints[-1] @ np.linalg.inv(T0)  # T0 → the last waypoint, world frame
        end = knife @ M[:3, :3].T + M[:3, 3]
        low = float(end[:, 2].min())
        edge = end[end[:, 2] <= low + 0.01, :2]
        d, _ = cKDTree(fruit[:, :2]).query(edge, k=1)
        carry = float(np.linalg.norm(waypoints[-1][:2, 3] - T0[:2, 3]))
        if low <= goal or float(d.min()) > self.over_m or carry > self.settle_m:
            return waypoints  # deep enough, not over the fruit, or still carried across it
        want = max(goal, min(low, float(knife[:, 2].min()) - self.stride_m))
        out, n = [], len(waypoints)
        for k, W in enumerate(waypoints):
            V = W.copy()
            V[2, 3] -= (low - want) * (k + 1) / n
            out.append(V)
        return out


def _lowest(points: np.ndarray, M: np.ndarray) -> float:
    """The lowest z of `points` (N, 3, world) moved by the world-frame transform M (4, 4)."""
    return float((points @ M[:3, :3].T + M[:3, 3])[:, 2].min())


def knife_points(region: np.ndarray, obs, table_z: float = 0.0) -> np.ndarray:
    """The grounded knife (often the coloured handle only: the steel blade is another colour) (N, 3)
    plus the camera points continuing it along its axis (the blade lying on its edge) → (M, 3)."""
    c = region[:, :2].mean(axis=0)
    ax = np.linalg.svd(region[:, :2] - c, full_matrices=False)[2][0]
    valid = np.isfinite(obs.depth) & (obs.depth > 0)
    if obs.self_mask is not None:
        valid &= ~obs.self_mask
    pts = obs.points(valid)[0]
    rel = pts[:, :2] - c
    s, lat = rel @ ax, rel @ np.array([-ax[1], ax[0]])
    near = (np.abs(lat) < 0.015) & (pts[:, 2] > table_z + 0.008) & (pts[:, 2] < table_z + 0.06) & (np.abs(s) < 0.3)
    s_reg = (region[:, :2] - c) @ ax
    lo, hi = float(s_reg.min()), float(s_reg.max())
    for sign in (1.0, -1.0):  # walk out from each end while the corridor points stay connected
        ss = np.sort(sign * s[near & (sign * s > (hi if sign > 0 else -lo))])
        end = hi if sign > 0 else -lo
        for v in ss:
            if v - end > 0.015:
                break
            end = v
        if sign > 0:
            hi = end
        else:
            lo = -end
    extra = pts[near & (s >= lo) & (s <= hi)]
    return np.concatenate([region, extra]).astype(np.float32)


def voxel_down(pts: np.ndarray, voxel_m: float) -> np.ndarray:
    """One point (the first) per voxel: even density, so a thin part (a blade) keeps its share of queries."""
    _, idx = np.unique(np.floor(pts / voxel_m).astype(np.int64), axis=0, return_index=True)
    return pts[np.sort(idx)]


def knife_grasps(knife: np.ndarray, reachable: Reach) -> list[GraspCandidate]:
    """Top-down grasps across the knife's handle (the knife lies blade-edge down, so this holds it
    ready to cut), fingertips at 55 % of the handle's height; each carries the knife's points."""
    u, hc, _ = knife_parts(knife)
    pos = np.array([hc[0], hc[1], 0.55 * hc[2]])
    lat = np.cross([0.0, 0.0, 1.0], u)
    out = []
    for k, y in enumerate((lat, -lat)):
        T = frame(pos, np.array([0.0, 0.0, -1.0]), y)
        yaw = float(np.arctan2(T[1, 0], T[0, 0]))
        g = GraspCandidate(T, 0.022, 0.0, yaw, object_points=voxel_down(knife, 0.005))
        if reachable(T) and reachable(g.pregrasp()):
            g.score = 1.0 - abs(((yaw - np.pi) + np.pi) % (2 * np.pi) - np.pi) / np.pi  # near the home yaw (x = +x)
            out.append(g)
    out.sort(key=lambda g: -g.score)
    return out


PLUGIN = Cut()
