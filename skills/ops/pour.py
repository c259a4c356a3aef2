"""pour: tilt the held container `angle_deg` over the target container, hold the tilt, turn it back
upright and lift; judged by the hand's turn since the step's start. Its grasp is a side grasp whose
approach is the tilt axis, so the tilt is a roll of the wrist (joint 7)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.spatial.transform import Rotation

from bridgeact.geometry.shapes import pour_lip, rim_geometry
from bridgeact.grounding.base import Region
from bridgeact.skills.behaviours import held_or_seen_tool
from bridgeact.skills.constraints import Constraint, chained
from bridgeact.skills.context import SkillContext
from bridgeact.skills.grasp import MAX_OPEN_M, GraspCandidate, chain_reach
from bridgeact.skills.plugin import Behaviour, FlowOp, PostCondition
from bridgeact.skills.poses import flip, frame, rotated_about
from bridgeact.skills.release import Retreat
from bridgeact.skills.state import StepState
from bridgeact.spec import Step
from bridgeact.spec.catalogue import CONTAINERS
from bridgeact.spec.ops import AFFORDANCES, OpSpec

SPEC = OpSpec("pour", "o2o", CONTAINERS + ("plate",), tool_types=CONTAINERS, holds="tool", params=AFFORDANCES["pour"],
              turns=True, description="tilt the held container over the target container")
TILT_SLACK_DEG = 20.0  # poured: the hand turned to within this of `angle_deg`


class Pour(FlowOp):
    spec = SPEC
    reground_target = False  # the target container does not move: aimed at as first seen

    def constraint(self, ctx: SkillContext, state: StepState, step: Step) -> Constraint | None:
        """The lip over the target (`aim: target`), then the tilt toward it about the lip (`tilt: angle`);
        None when both are the flow's."""
        def target() -> np.ndarray | None:  # the target container as first seen (`reground_target` is off)
            return None if state.target_region is None else state.target_region.points

        def upright() -> np.ndarray | None:  # T_world_ee at the step's start: the container upright
            return state.T_start

        tool = held_or_seen_tool(ctx, state, step)
        parts = ([LipOverTarget(tool, target, upright)] if self.value(step, "aim") != "flow" else []) + \
                ([TiltAboutLip(tool, target, upright, float(self.value(step, "angle_deg")))]
                 if self.value(step, "tilt") != "flow" else [])
        return chained(parts)

    def post_condition(self, ctx: SkillContext, state: StepState, step: Step) -> PostCondition:
        need = float(self.value(step, "angle_deg")) - TILT_SLACK_DEG

        def tilted() -> str | None:  # the held container's tilt: the hand's turn since the step's start (upright)
            R = state.T_start[:3, :3].T @ ctx.robot.tcp()[:3, :3]
            tilt = float(np.degrees(Rotation.from_matrix(R).magnitude()))
            return None if tilt >= need else f"tilted {tilt:.0f}°, need ≥ {need:.0f}°"
        return tilted

    def ending(self, ctx: SkillContext, state: StepState, step: Step) -> list[Behaviour]:
        return [Retreat(ctx, state, 0.08, upright=True, dwell_s=1.5)]  # the contents run out, then upright

    def tool_grasps_toward(self, ctx: SkillContext, obs, pts: np.ndarray, step: Step, target: Region) -> list | None:
        return pour_grasps(pts, target.points, ctx.robot.reachable_chain, float(self.value(step, "angle_deg")),
                           ctx.robot.tcp())


def pour_grasps(cup: np.ndarray, target: np.ndarray, reachable_chain: Callable[[list[np.ndarray]], bool],
                angle_deg: float, T_now: np.ndarray | None = None) -> list[GraspCandidate]:
    """Side grasps on an upright container (N, 3) for pouring into `target` (M, 3), best first.

    The approach is the tilt axis z × d (pointing away from the robot), turned about the
    vertical by up to 30° and pitched down up to 15° where the wrist needs it; a candidate
    must reach its pregrasp, the grasp, the lift, the pose over the target and the tilted
    poses (0.3 and 1.0 of the angle, as the keypoint flow tilts) in turn, IK seeded along
    (from the current T_world_ee `T_now` through interpolated poses, as the controller tracks).
    Each carries the container's points (the held model). A container too wide for the hand to span
    is pinched at its wall from above instead (`pour_rim_grasps`).
    """
    c, r, top, bottom = rim_geometry(cup)
    lip, goal, d = pour_lip(cup, target)
    axis = np.cross([0.0, 0.0, 1.0], d)  # the tilt axis
    if 2 * r + 0.01 > MAX_OPEN_M:
        return pour_rim_grasps(cup, target, reachable_chain, angle_deg, T_now)
    a0 = axis if axis @ np.array([c[0], c[1], 0.0]) > 0 else -axis  # approach away from the robot base
    pos = np.array([c[0], c[1], bottom + 0.6 * (top - bottom)])
    out = []
    for yaw_deg in (0.0, 15.0, -15.0, 30.0, -30.0):
        for pitch_deg in (0.0, 15.0):
            pr = np.radians(pitch_deg)
            a = Rotation.from_euler("z", yaw_deg, degrees=True).apply(a0) * np.cos(pr) + [0.0, 0.0, -np.sin(pr)]
            for k, T in enumerate((frame(pos, a, d), flip(frame(pos, a, d)))):
                g = GraspCandidate(T, 2 * r, 0.0, np.radians(yaw_deg), approach=a, object_points=cup)
                n = pour_chain(g, lip, goal, axis, angle_deg, reachable_chain, T_now)
                if n < 3:  # the grasp itself is out of reach
                    continue
                g.score = n - 0.01 * abs(yaw_deg) - 0.02 * pitch_deg - 0.05 * k
                out.append(g)
        if out and max(g.score for g in out) > 6.0:  # a full chain: stop turning further
            break
    out.sort(key=lambda g: -g.score)
    return out


def pour_chain(g: GraspCandidate, lip: np.ndarray, goal: np.ndarray, axis: np.ndarray, angle_deg: float,
               reachable_chain: Callable[[list[np.ndarray]], bool], T_now: np.ndarray | None) -> int:
    """How much of a pour from grasp `g` the arm reaches in turn (`chain_reach`): pregrasp, grasp, the
    lift (the lip to its goal's height), over the target (the lip at its goal), tilted 0.3 and 1.0 of
    `angle_deg` about `axis` (3,) through the goal."""
    T = g.T_world_ee
    lift, over = T.copy(), T.copy()
    lift[2, 3] += goal[2] - lip[2]
    over[:3, 3] += goal - lip
    tilted = [rotated_about(over, axis, np.radians(angle_deg) * f, goal) for f in (0.3, 1.0)]
    return chain_reach(g, [lift, over, *tilted], reachable_chain, T_now)


def pour_rim_grasps(cup: np.ndarray, target: np.ndarray, reachable_chain: Callable[[list[np.ndarray]], bool],
                    angle_deg: float, T_now: np.ndarray | None = None, wall_m: float = 0.006) -> list[GraspCandidate]:
    """Top-down pinches of a wide container's wall (N, 3) for pouring into `target` (M, 3), best first:
    one finger inside and one outside the wall where the tilt axis z × d crosses it (either side, the
    wall turned up to 30° round the rim; not where something sticks out past it: a mug's handle), closing radially, so the pour tilts
    the hand about its closing axis; scored by how much of the pour the arm reaches (`pour_chain`). Each
    carries the container's points (the held model the pour's queries and re-grounding use)."""
    c, r, top, _ = rim_geometry(cup)
    if not 0.02 < r < 0.12:
        return []
    lip, goal, d = pour_lip(cup, target)
    axis = np.cross([0.0, 0.0, 1.0], d)  # the tilt axis
    rad = np.linalg.norm(cup[:, :2] - c, axis=1)
    sticking = np.arctan2(cup[rad > r + 0.012, 1] - c[1], cup[rad > r + 0.012, 0] - c[0])  # a mug's handle
    out = []
    for side in (1.0, -1.0):
        for turn_deg in (0.0, 15.0, -15.0, 30.0, -30.0):
            u = Rotation.from_euler("z", turn_deg, degrees=True).apply(side * axis)  # radial, outward
            th = np.arctan2(u[1], u[0])
            if len(sticking) and np.min(np.abs(np.angle(np.exp(1j * (sticking - th))))) < np.radians(40):
                continue
            pos = np.array([c[0] + u[0] * (r - wall_m / 2), c[1] + u[1] * (r - wall_m / 2), max(top - 0.02, 0.015)])
            for k, T in enumerate((frame(pos, [0.0, 0.0, -1.0], u), flip(frame(pos, [0.0, 0.0, -1.0], u)))):
                g = GraspCandidate(T, wall_m, 0.0, float(np.arctan2(T[1, 0], T[0, 0])), open_m=0.04,
                                   object_points=cup)  # the held model: the wall pinch hides its far side
                n = pour_chain(g, lip, goal, axis, angle_deg, reachable_chain, T_now)
                if n < 3:  # the grasp itself is out of reach
                    continue
                g.score = n - 0.01 * abs(turn_deg) - 0.05 * k
                out.append(g)
    out.sort(key=lambda g: -g.score)
    return out


def lip_in_hand(read_tool: Callable[[np.ndarray], np.ndarray | None], tgt: np.ndarray | None,
                T0: np.ndarray, Tu: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(the held container's lip in the TCP frame (3,), its goal (3,) and the pour direction d (3,), world)
    with the hand at T0 turned back upright (the orientation of the step's start `Tu`; T0's own when None):
    `pour_lip` reads the rim of an upright container. None when the container or the target is not seen."""
    Tv = T0.copy()
    if Tu is not None:
        Tv[:3, :3] = Tu[:3, :3]
    cup = read_tool(Tv)
    if cup is None or tgt is None or len(cup) < 10 or len(tgt) < 5:
        return None
    lip, goal, d = pour_lip(cup, tgt)
    return Tv[:3, :3].T @ (lip - Tv[:3, 3]), goal, d


@dataclass(frozen=True)
class LipOverTarget:
    """pour: the lip ends over the target. The held container's lip (the rim point facing the target,
    `pour_lip`, with the hand at the prediction's start turned back upright: `lip_in_hand`) is carried
    with each waypoint; every waypoint is shifted horizontally by the offset of the lip at the last
    waypoint from its goal over the target's near side, ramped over the waypoints, at most `max_shift_m`
    per prediction. The flow decides the lift, the target where the lip goes. Camera only:
    `read_tool(T_world_ee)` → the held container's points (N, 3) with the hand there, `read_target()` →
    the target's points (M, 3) as first seen, `read_upright()` → T_world_ee at the step's start (None:
    the prediction's start is taken as upright); the container or the target None: the waypoints are
    kept."""
    relaxable = True  # FollowWaypoints drops it for a prediction the arm cannot follow

    read_tool: Callable[[np.ndarray], np.ndarray | None]
    read_target: Callable[[], np.ndarray | None]
    read_upright: Callable[[], np.ndarray | None] = lambda: None
    max_shift_m: float = 0.1

    def __call__(self, waypoints: list[np.ndarray], T0: np.ndarray) -> list[np.ndarray]:
        seen = None if not waypoints else lip_in_hand(self.read_tool, self.read_target(), T0, self.read_upright())
        if seen is None:
            return waypoints
        lip_ee, goal, _ = seen
        W = waypoints[-1]
        d = goal[:2] - (W[:3, :3] @ lip_ee + W[:3, 3])[:2]
        d *= min(1.0, self.max_shift_m / max(float(np.linalg.norm(d)), 1e-9))
        out, n = [], len(waypoints)
        for k, W in enumerate(waypoints):
            V = W.copy()
            V[:2, 3] += d * (k + 1) / n
            out.append(V)
        return out


@dataclass(frozen=True)
class TiltAboutLip:
    """pour: with the lip over the target, the held container turns toward it about its lip, at least
    `stride_deg` per prediction until `angle_deg`. The lip and the tilt axis z × d come from the hand at
    the prediction's start turned back upright (`lip_in_hand`), upright from the step's start
    (`read_upright()`); each waypoint keeps the lip where the flow (and `LipOverTarget`) put it and is
    turned, from upright, by the larger of the flow's own tilt toward the target and the stride's ramp
    from the tilt at the prediction's start (the flow's turn about other axes is not followed: the grasp
    was planned for this tilt). A waypoint whose lip is not within `over_m` of its goal across (or of a
    prediction whose last one is not) keeps the tilt the prediction starts with (nothing poured beside
    the target); one over it but below the target's
    top + `clear_m` is raised to it first. The flow decides where the lip goes and how fast it tilts
    beyond the stride. Camera only, as `LipOverTarget`; the upright pose None: the waypoints are kept."""
    relaxable = True  # FollowWaypoints drops it for a prediction the arm cannot follow

    read_tool: Callable[[np.ndarray], np.ndarray | None]
    read_target: Callable[[], np.ndarray | None]
    read_upright: Callable[[], np.ndarray | None]
    angle_deg: float
    stride_deg: float = 30.0
    over_m: float = 0.03
    clear_m: float = 0.02

    def __call__(self, waypoints: list[np.ndarray], T0: np.ndarray) -> list[np.ndarray]:
        Tu, tgt = self.read_upright(), self.read_target()
        seen = None if Tu is None or not waypoints else lip_in_hand(self.read_tool, tgt, T0, Tu)
        if seen is None:
            return waypoints
        lip_ee, goal, d = seen
        axis = np.cross([0.0, 0.0, 1.0], d)  # a turn about it takes the container's up toward d

        def tilt(W: np.ndarray) -> float:  # the container's tilt toward d with the hand at W (rad)
            up = W[:3, :3] @ Tu[:3, :3].T[:, 2]
            return float(np.arctan2(up @ d, up[2]))

        def lip(W: np.ndarray) -> np.ndarray:  # the lip with the hand at W
            return W[:3, :3] @ lip_ee + W[:3, 3]

        end = lip(waypoints[-1])
        over = float(np.linalg.norm(end[:2] - goal[:2])) < self.over_m
        rise = max(0.0, float(np.percentile(tgt[:, 2], 95)) + self.clear_m - end[2]) if over else 0.0
        a0, goal_rad = tilt(T0), np.radians(self.angle_deg)
        a_end = min(goal_rad, max(a0 + np.radians(self.stride_deg), tilt(waypoints[-1]))) if over else a0
        out, n = [], len(waypoints)
        for k, W in enumerate(waypoints):
            here = float(np.linalg.norm(lip(W)[:2] - goal[:2])) < self.over_m  # this waypoint's lip over it
            want = float(np.clip(max(tilt(W), a0 + (a_end - a0) * (k + 1) / n), 0.0, goal_rad)) \
                if over and here else a0
            R = Rotation.from_rotvec(axis * want).as_matrix() @ Tu[:3, :3]  # the hand turned from upright
            V = np.eye(4)
            V[:3, :3] = R
            V[:3, 3] = lip(W) + [0.0, 0.0, rise * (k + 1) / n] - R @ lip_ee  # the lip kept where W puts it
            out.append(V)
        return out


PLUGIN = Pour()
