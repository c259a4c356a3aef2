"""`keypoint`: the straight-line keypoint baseline (not a learned model).

For each op it places a few hand-written keypoints (lift point, above-target
point, contact point, goal point) computed from the grounded query points and
the op's parameters alone, and moves the rigid set of manipulated queries along
straight segments between them over the T frames of the horizon (pour adds a
tilt about the lip at the last frame). It is the comparison baseline for the
flow model.
Frames: world, metres; the robot base is at the origin.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.spatial.transform import Rotation

from bridgeact.geometry.articulation import ARC_STEP_RAD, BOTTOM_PULL_FRACTION, arc_frames, door_state, door_turn, is_hinged
from bridgeact.flow.base import HORIZON, FlowPredictor, FlowQuery
from bridgeact.geometry.shapes import across_long_axis, bottom_f, footprint, knife_parts, pour_lip, push_contact, push_direction, support_height, toward_robot
from bridgeact.spec.ops import AFFORDANCES, DRAWER_TRAVEL_M, affordance_params


def _polyline(n_frames: int, keypoints: list[np.ndarray]) -> np.ndarray:
    """Keypoints (each (3,)) → (T, 3): one frame per keypoint when counts match, else equal arc steps."""
    k = np.stack([np.asarray(p, dtype=float) for p in keypoints])
    if len(k) == n_frames:  # one frame per keypoint: no corner cutting
        return k.copy()
    seg = np.linalg.norm(np.diff(k, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] < 1e-9:
        return np.repeat(k[:1], n_frames, axis=0)
    u = np.linspace(0.0, s[-1], n_frames)
    return np.stack([np.interp(u, s, k[:, d]) for d in range(3)], axis=1)


@dataclass
class _Scene:
    """What every op's keypoints start from: the query's grounded points (world, metres) and the horizon."""
    q: FlowQuery
    T: int  # frames of the horizon
    clearance: float  # carry height above the target's top (place)

    def __post_init__(self) -> None:
        q = self.q
        self.p = affordance_params(q.op, q.params) if q.op in AFFORDANCES else dict(q.params)  # the spec's defaults
        self.tool, self.tgt = q.tool, q.target  # tool (Nt, 3), target (Ng, 3)
        self.ct, self.cg = self.tool.mean(0), self.tgt.mean(0)  # role centroids (3,)
        self.top, self.bottom = float(np.percentile(self.tgt[:, 2], 95)), float(self.tool[:, 2].min())
        self.zero = np.zeros(3)
        self.still = np.zeros((self.T, 3))  # a role that does not move

    def rot(self) -> np.ndarray:
        """Per-frame tool rotations (T, 3, 3), all identity."""
        return np.repeat(np.eye(3)[None], self.T, axis=0)

    def goal_index(self, n_goals: int, t: int) -> int:
        """The goal frame t (≥ 1) heads for when `n_goals` goals share the T − 1 frames after the first."""
        return min(n_goals - 1, t - 1 + max(0, n_goals - (self.T - 1)))


Plan = tuple[np.ndarray, np.ndarray, np.ndarray]  # tool path (T, 3), target path (T, 3), tool rotations (T, 3, 3)


def _pickup(s: _Scene) -> Plan:
    path = _polyline(s.T, [s.zero, np.array([0.0, 0.0, float(s.p["height_m"])])])
    return path, path, s.rot()


def _place(s: _Scene) -> Plan:
    carry = max(s.top + s.clearance, s.bottom + 0.03) - s.bottom
    d = np.array([s.cg[0] - s.ct[0], s.cg[1] - s.ct[1], 0.0])
    goal_z, hollow = support_height(s.tgt)  # on top of a plate, onto the floor of a bowl
    kps = [s.zero, [0, 0, carry], d + [0, 0, carry], d + [0, 0, goal_z + (0.015 if hollow else 0.012) - s.bottom]]
    return _polyline(s.T, kps), s.still, s.rot()


def _door(s: _Scene) -> Plan | None:
    """A door: the held handle (the pads' centroid ct) turns about the hinge seen in the object's points; the
    hand turns with it (rot[t] = R_t about the hinge line). None for a drawer or no hinge seen."""
    q = s.q
    if not is_hinged(q.text):
        return None
    state = (q.context["hinge"], float(q.context["door_angle"])) if "hinge" in q.context \
        else door_state(np.asarray(q.context.get("target_points", s.tgt)), s.ct)
    if state is None:
        return None
    hinge, angle = state
    frac = float(s.p["fraction"])
    if q.op == "open" and hinge.kind == "bottom":  # pulled this far; pushed down the rest
        frac = min(frac, BOTTOM_PULL_FRACTION)
    turn = door_turn(q.op, frac, angle)
    n = max(s.T, int(np.ceil(turn / ARC_STEP_RAD)) + 1)  # more frames than the horizon on an arc
    pos, rot = arc_frames(s.ct, hinge, turn, n, opening=q.op == "open")
    path = pos - s.ct
    return path, path, rot


def _slide(s: _Scene) -> Plan:
    """open / pull / close along the line toward the robot (a drawer, a pulled block)."""
    u = toward_robot(s.cg) * (-1.0 if s.q.op == "close" else 1.0)
    dist = float(s.p["distance_m"]) if s.q.op == "pull" else DRAWER_TRAVEL_M
    path = _polyline(s.T, [s.zero, u * dist])
    return path, path, s.rot()


def _push(s: _Scene) -> Plan:
    u = push_direction(s.p["direction"], s.cg)
    contact = push_contact(s.tgt, u)
    dist = float(s.p["distance_m"])
    above = contact + [0, 0, 0.08]
    kps = [s.zero, above - s.ct, contact - s.ct, contact + u * dist - s.ct]
    return _polyline(s.T, kps), np.stack([s.zero, s.zero, s.zero, u * dist])[:s.T], s.rot()


def _press(s: _Scene) -> Plan:
    pad = float(s.tool[:, 2].min())
    dz = s.top - pad
    dx, dy = s.cg[0] - s.ct[0], s.cg[1] - s.ct[1]
    kps = [s.zero, [dx, dy, dz + 0.05], [dx, dy, dz + 0.005], [dx, dy, dz - 0.015]]
    return _polyline(s.T, kps), s.still, s.rot()


def _cut(s: _Scene) -> Plan:
    tool, tgt, ct, cg, top = s.tool, s.tgt, s.ct, s.cg, s.top
    u, hc, blade = knife_parts(tool)
    rot = s.rot()
    if blade.sum() < 3:  # no blade seen: bring the tool's centre over the fruit, then down
        tip = float(tool[:, 2].min())
        d = np.array([cg[0] - ct[0], cg[1] - ct[1], 0.0])
        kps = [s.zero, d + [0, 0, top + 0.04 - tip], d + [0, 0, top + 0.01 - tip], d + [0, 0, bottom_f(tgt) - tip]]
        return _polyline(s.T, kps), s.still, rot
    # the blade's point at 55 % of its length goes over the fruit's centre (the blade turned
    # across an elongated fruit), just above its top, then down through it to its bottom
    bs = (tool[blade, :2] - hc[:2]) @ u[:2]
    # the knife rests on its edge: its lowest seen point stands for the edge's height
    pivot = np.array([*(hc[:2] + u[:2] * (bs.min() + 0.55 * np.ptp(bs))), float(tool[:, 2].min())])
    cf, _ = footprint(tgt)
    Rz = Rotation.from_rotvec([0.0, 0.0, across_long_axis(u, tgt)]).as_matrix()
    path = np.zeros((s.T, 3))
    goals = [top + 0.05, top + 0.012, bottom_f(tgt) - 0.003]
    for t in range(1, s.T):
        z = goals[s.goal_index(len(goals), t)]
        rot[t] = Rz
        path[t] = np.array([cf[0], cf[1], z]) + Rz @ (ct - pivot) - ct  # pivot → goal, turned by Rz
    return path, s.still, rot


def _hang_threaded(s: _Scene) -> Plan | None:
    """The held mug's ring threaded over the hook's peg, from the whole grounded sets; None without them or
    when no ring or no peg is found in them."""
    q = s.q
    if "tool_points" not in q.context or "target_points" not in q.context:
        return None
    from bridgeact.geometry.hang import hang_keypoints, mug_handle, peg_geometry

    try:
        H = mug_handle(np.asarray(q.context["tool_points"]))
        P = peg_geometry(np.asarray(q.context["target_points"]))
    except (ValueError, IndexError):  # no ring or no peg in the points: the plain keypoints
        return None
    goals = hang_keypoints(H, P)  # (hole goal, yaw) per frame after the first
    rot = s.rot()
    path = np.zeros((s.T, 3))
    for t in range(1, s.T):
        g, yaw = goals[s.goal_index(len(goals), t)]
        rot[t] = Rotation.from_rotvec([0.0, 0.0, yaw]).as_matrix()
        path[t] = g + rot[t] @ (s.ct - H.hole) - s.ct  # points p → goal + R (p − hole)
    return path, s.still, rot


def _hang_plain(s: _Scene) -> Plan:
    """Without a ring or peg fit: 8 cm in front of the seen peg tip and 3 cm above it, over the tip, then 3 cm
    along the peg toward the post."""
    tgt, cg = s.tgt, s.cg
    peg = tgt[np.argmax(tgt @ np.r_[toward_robot(cg)[:2], 0.0] + 0.5 * tgt[:, 2])]  # peg tip
    u = toward_robot(cg)
    d = peg - s.ct
    kps = [s.zero, d + u * 0.08 + [0, 0, 0.03], d + [0, 0, 0.03], d - u * 0.03 - [0, 0, 0.0]]
    return _polyline(s.T, kps), s.still, s.rot()


def _pour(s: _Scene) -> Plan:
    """Lift straight up, carry the lip over the target (starting to tilt), tilt about the lip."""
    angle = np.radians(float(s.p["angle_deg"]))
    lip, goal, d = pour_lip(s.tool, s.tgt)
    axis = np.cross([0.0, 0.0, 1.0], d)  # z × d: tips the opening toward d
    rot = s.rot()
    path = np.zeros((s.T, 3))
    path[1:-2] = [0.0, 0.0, goal[2] - lip[2]]
    for t, frac in ((s.T - 2, 0.3), (s.T - 1, 1.0)):
        rot[t] = Rotation.from_rotvec(axis * angle * frac).as_matrix()
        path[t] = goal + rot[t] @ (s.ct - lip) - s.ct  # points p → goal + R (p − lip)
    return path, s.still, rot


def _grasp(s: _Scene) -> Plan:
    return s.still, s.still, s.rot()


# op → its planners, tried in order: the first that answers (not None) gives the keypoints
PLANNERS: dict[str, tuple[Callable[[_Scene], Plan | None], ...]] = {
    "pickup": (_pickup,), "place": (_place,), "open": (_door, _slide), "close": (_door, _slide),
    "pull": (_slide,), "push": (_push,), "press": (_press,), "cut": (_cut,),
    "hang_on": (_hang_threaded, _hang_plain), "pour": (_pour,), "grasp": (_grasp,),
}


class KeypointFlow(FlowPredictor):
    name = "keypoint"
    closed_loop_replans = 4  # each prediction is the whole motion

    def __init__(self, horizon: int = HORIZON, carry_clearance_m: float = 0.06) -> None:
        self.horizon = horizon
        self.clearance = carry_clearance_m

    def plan(self, q: FlowQuery) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """→ tool path (T, 3), target path (T, 3) as translations, and per-frame tool rotations (T, 3, 3)."""
        scene = _Scene(q, self.horizon, self.clearance)
        for planner in PLANNERS.get(q.op, ()):
            out = planner(scene)
            if out is not None:
                return out
        raise ValueError(f"the keypoint baseline has no keypoints for op `{q.op}`")

    def predict(self, query: FlowQuery, seed: int = 0) -> np.ndarray:
        tool_path, tgt_path, rot = self.plan(query)  # (T, 3), (T, 3), (T, 3, 3)
        ct = query.tool.mean(0)
        rel = query.tool - ct  # rotate the tool set about its own centroid
        n = len(tool_path)  # the horizon's frames (door arcs: one per ARC_STEP_RAD)
        tool = np.stack([ct + tool_path[t] + rel @ rot[t].T for t in range(n)], axis=1)
        target = query.target[:, None, :] + tgt_path[None]
        if query.op in ("open", "close"):  # the held door turns rigidly with the hand (about ct)
            target = np.stack([ct + tool_path[t] + (query.target - ct) @ rot[t].T for t in range(n)], axis=1)
        return np.concatenate([tool, target], axis=0).astype(np.float32)  # (Nq, T, 3)
