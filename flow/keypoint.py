"""`keypoint`: the straight-line keypoint baseline (not a learned model).

For each op it places a few hand-written keypoints (lift point, above-target
point, contact point, goal point) computed from the grounded query points and
the op's parameters alone, and moves the rigid set of manipulated queries along
straight segments between them over the T frames of the horizon (pour adds a
tilt about the lip at the last frame). It is the comparison baseline for the
flow model and the default motion source until the shipped checkpoint lands.
Frames: world, metres; the robot base is at the origin.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from flow.articulation import ARC_STEP_RAD, BOTTOM_PULL_FRACTION, arc_frames, door_state, door_turn, is_hinged
from flow.base import HORIZON, FlowPredictor, FlowQuery, register_flow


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


def support_height(target: np.ndarray) -> tuple[float, bool]:
    """Where a placed object's bottom should go on `target` (N, 3): its top, or its floor if hollow.

    → (z, hollow). A container shows a rim much higher than the points near its centre.
    """
    top = float(np.percentile(target[:, 2], 95))
    c = target[:, :2].mean(axis=0)
    r = np.linalg.norm(target[:, :2] - c, axis=1)
    centre = target[r < 0.4 * max(float(np.percentile(r, 90)), 1e-3)]
    if len(centre) >= 5:
        floor = float(np.percentile(centre[:, 2], 20))
        if top - floor > 0.02:
            return floor, True
    return top, False


def fit_circle(xy: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares circle through (N, 2) points (Kåsa fit) → centre (2,), radius."""
    A = np.c_[2 * xy, np.ones(len(xy))]
    b = (xy ** 2).sum(1)
    sol = np.linalg.lstsq(A, b, rcond=None)[0]
    c = sol[:2]
    return c, float(np.sqrt(max(sol[2] + c @ c, 1e-8)))


def rim_geometry(pts: np.ndarray) -> tuple[np.ndarray, float, float, float]:
    """An upright container's points (N, 3) → (rim centre xy (2,), radius, top z, bottom z).

    The rim (the top 12 mm slab) is fitted with a least-squares circle: its centre is the axis
    and its radius the container's, also where the camera sees only part of the round.
    """
    top = float(np.percentile(pts[:, 2], 97))
    slab = pts[pts[:, 2] > top - 0.012]
    if len(slab) < 5:
        slab = pts
    c, r = fit_circle(slab[:, :2])
    return c, r, top, float(pts[:, 2].min())


def footprint(pts: np.ndarray) -> tuple[np.ndarray, float]:
    """Points (N, 3) → (bounding-box middle xy (2,), half the smaller horizontal extent)."""
    lo, hi = pts[:, :2].min(axis=0), pts[:, :2].max(axis=0)
    return (lo + hi) / 2, float(np.min(hi - lo)) / 2


def pour_lip(tool: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Held upright container (N, 3) and target (M, 3) → (lip point (3,), lip goal (3,), pour direction d (3,)).

    The lip is the rim point facing the target; its goal is over the target's inner part (short
    of the centre by 0.3 of the target's radius), high enough that the upright container's
    bottom clears the target's rim.
    """
    c, r, top, bottom = rim_geometry(tool)
    cg, rg = footprint(target)
    d = np.array([*(cg - c), 0.0])
    d /= max(np.linalg.norm(d), 1e-6)
    lip = np.array([c[0], c[1], top]) + d * r
    top_t = float(np.percentile(target[:, 2], 95))
    goal = np.array([cg[0], cg[1], top_t + (top - bottom) + 0.02]) - d * 0.3 * rg
    return lip, goal, d


def knife_parts(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A knife's points (N, 3) → (u (3,): horizontal unit axis from the handle toward the blade,
    handle centre (3,) at the handle's top, blade mask (N,)).

    Seen from above, the handle's top face is wide (≈ 2 cm across the axis) and the blade thin
    (its edge and one face project onto a few mm): the handle is the run of wide 1 cm bins.
    """
    c = pts[:, :2].mean(axis=0)
    ax = np.linalg.svd(pts[:, :2] - c, full_matrices=False)[2][0]
    s, lat = (pts[:, :2] - c) @ ax, (pts[:, :2] - c) @ np.array([-ax[1], ax[0]])
    edges = np.arange(s.min(), s.max() + 0.01, 0.01)
    k = np.clip(np.digitize(s, edges) - 1, 0, len(edges) - 1)
    up = pts[:, 2] > float(np.percentile(pts[:, 2], 2)) + 0.006  # not the table's speckle at its foot
    width = np.array([np.ptp(lat[(k == b) & up]) if np.sum((k == b) & up) >= 3 else 0.0 for b in range(len(edges))])
    wide = np.flatnonzero(width > max(0.6 * width.max(), 0.008))
    if len(wide) == 0:  # no wide run seen (a sparse or edge-on view): call the nearer half the handle
        wide = np.flatnonzero(edges <= float(np.median(s)))
        wide = wide if len(wide) else np.array([0])
    h0, h1 = edges[wide.min()], edges[wide.max()] + 0.01  # the handle's extent along the axis
    if np.sum(s > h1) < np.sum(s < h0):  # the blade is on the side with more thin points
        ax, s, h0, h1 = -ax, -s, -h1, -h0
    u = np.array([ax[0], ax[1], 0.0])
    hc = np.array([*(c + ax * (h0 + h1) / 2), float(np.percentile(pts[s <= h1, 2], 90))])
    return u, hc, s > h1 + 0.003


def bottom_f(pts: np.ndarray) -> float:
    """The lowest seen point of an object standing on the table (z)."""
    return float(pts[:, 2].min())


def _across(u: np.ndarray, fruit: np.ndarray) -> float:
    """Yaw (rad) turning the blade direction u (3,) across an elongated fruit's long axis (0 for round ones)."""
    xy = fruit[:, :2] - fruit[:, :2].mean(axis=0)
    _, sv, Vt = np.linalg.svd(xy, full_matrices=False)
    if len(sv) < 2 or sv[0] < 1.6 * sv[1]:
        return 0.0
    want = np.array([-Vt[0][1], Vt[0][0]])  # perpendicular to the long axis
    yaws = [np.arctan2(w[1], w[0]) - np.arctan2(u[1], u[0]) for w in (want, -want)]
    yaws = [(y + np.pi) % (2 * np.pi) - np.pi for y in yaws]
    return float(min(yaws, key=abs))


def _toward_robot(c: np.ndarray) -> np.ndarray:
    """Unit horizontal vector from a point toward the robot base."""
    v = np.array([-c[0], -c[1], 0.0])
    n = np.linalg.norm(v)
    return v / n if n > 1e-6 else np.array([-1.0, 0.0, 0.0])


DIRECTIONS = {"away_from_robot": None, "toward_robot": None, "left": np.array([0.0, 1.0, 0.0]),
              "right": np.array([0.0, -1.0, 0.0])}


def push_direction(name: str, c: np.ndarray) -> np.ndarray:
    """Unit horizontal push direction for a `direction` word at target centroid `c` (world)."""
    u = DIRECTIONS.get(name)
    if u is None:
        u = _toward_robot(c) * (1.0 if name == "toward_robot" else -1.0)
    return u


def push_contact(target: np.ndarray, u: np.ndarray, standoff_m: float = 0.025) -> np.ndarray:
    """Where the pusher goes before the stroke: behind `target` (N, 3) w.r.t. `u`, low.

    Partial views bias the mean toward the camera, so the extent's midpoint along `u` is the centre.
    """
    cg = target.mean(0)
    along = target @ u
    lo, hi = float(along.min()), float(along.max())
    mid = cg + u * ((lo + hi) / 2 - float(cg @ u))
    contact = mid - u * ((hi - lo) / 2 + standoff_m)
    bottom = float(target[:, 2].min())
    contact[2] = max(min(float(np.percentile(target[:, 2], 40)), bottom + 0.02), 0.02)
    return contact


@register_flow("keypoint")
class KeypointFlow(FlowPredictor):
    name = "keypoint"
    closed_loop_replans = 4  # each prediction is the whole motion

    def __init__(self, horizon: int = HORIZON, carry_clearance_m: float = 0.06) -> None:
        self.horizon = horizon
        self.clearance = carry_clearance_m

    def plan(self, q: FlowQuery) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """→ tool path (T, 3), target path (T, 3) as translations, and per-frame tool rotations (T, 3, 3)."""
        T, p = self.horizon, q.params
        tool, tgt = q.tool, q.target
        ct, cg = tool.mean(0), tgt.mean(0)
        top, bottom = float(np.percentile(tgt[:, 2], 95)), float(tool[:, 2].min())
        zero = np.zeros(3)
        still = np.zeros((T, 3))
        rot = np.repeat(np.eye(3)[None], T, axis=0)
        if q.op == "pickup":
            path = _polyline(T, [zero, np.array([0.0, 0.0, float(p.get("height_m", 0.15))])])
            return path, path, rot
        if q.op == "place":
            carry = max(top + self.clearance, bottom + 0.03) - bottom
            d = np.array([cg[0] - ct[0], cg[1] - ct[1], 0.0])
            goal_z, hollow = support_height(tgt)  # on top of a plate, onto the floor of a bowl
            kps = [zero, [0, 0, carry], d + [0, 0, carry], d + [0, 0, goal_z + (0.015 if hollow else 0.012) - bottom]]
            return _polyline(T, kps), still, rot
        if q.op in ("open", "close") and is_hinged(q.text):
            # a door: the held handle (the pads' centroid ct) turns about the hinge seen in the
            # object's points; the hand turns with it (rot[t] = R_t about the hinge line)
            state = (q.context["hinge"], float(q.context["door_angle"])) if "hinge" in q.context \
                else door_state(np.asarray(q.context.get("target_points", tgt)), ct)
            if state is not None:
                hinge, angle = state
                frac = float(p.get("fraction", 0.8 if q.op == "open" else 0.05))
                if q.op == "open" and hinge.kind == "bottom":  # pulled this far; pushed down the rest
                    frac = min(frac, BOTTOM_PULL_FRACTION)
                turn = door_turn(q.op, frac, angle)
                n = max(T, int(np.ceil(turn / ARC_STEP_RAD)) + 1)  # more frames than the horizon on an arc
                pos, rot = arc_frames(ct, hinge, turn, n, opening=q.op == "open")
                path = pos - ct
                return path, path, rot
        if q.op in ("open", "pull", "close"):
            u = _toward_robot(cg) * (-1.0 if q.op == "close" else 1.0)
            dist = float(p.get("distance_m", 0.15))
            path = _polyline(T, [zero, u * dist])
            return path, path, rot
        if q.op == "push":
            u = push_direction(p.get("direction", "away_from_robot"), cg)
            contact = push_contact(tgt, u)
            dist = float(p.get("distance_m", 0.1))
            above = contact + [0, 0, 0.08]
            kps = [zero, above - ct, contact - ct, contact + u * dist - ct]
            return _polyline(T, kps), np.stack([zero, zero, zero, u * dist])[:T], rot
        if q.op == "press":
            pad = float(tool[:, 2].min())
            dz = top - pad
            kps = [zero, [cg[0] - ct[0], cg[1] - ct[1], dz + 0.05], [cg[0] - ct[0], cg[1] - ct[1], dz + 0.005],
                   [cg[0] - ct[0], cg[1] - ct[1], dz - 0.015]]
            return _polyline(T, kps), still, rot
        if q.op == "cut":
            u, hc, blade = knife_parts(tool)
            if blade.sum() < 3:  # no blade seen: bring the tool's centre over the fruit, then down
                tip = float(tool[:, 2].min())
                d = np.array([cg[0] - ct[0], cg[1] - ct[1], 0.0])
                kps = [zero, d + [0, 0, top + 0.04 - tip], d + [0, 0, top + 0.01 - tip], d + [0, 0, bottom_f(tgt) - tip]]
                return _polyline(T, kps), still, rot
            # the blade's point at 55 % of its length goes over the fruit's centre (the blade turned
            # across an elongated fruit), just above its top, then down through it to its bottom
            bs = (tool[blade, :2] - hc[:2]) @ u[:2]
            # the knife rests on its edge: its lowest seen point stands for the edge's height
            pivot = np.array([*(hc[:2] + u[:2] * (bs.min() + 0.55 * np.ptp(bs))), float(tool[:, 2].min())])
            cf, _ = footprint(tgt)
            Rz = Rotation.from_rotvec([0.0, 0.0, _across(u, tgt)]).as_matrix()
            path = np.zeros((T, 3))
            goals = [top + 0.05, top + 0.012, bottom_f(tgt) - 0.003]
            for t in range(1, T):
                z = goals[min(len(goals) - 1, t - 1 + max(0, len(goals) - (T - 1)))]
                rot[t] = Rz
                path[t] = np.array([cf[0], cf[1], z]) + Rz @ (ct - pivot) - ct  # pivot → goal, turned by Rz
            return path, still, rot
        if q.op == "hang_on" and "tool_points" in q.context and "target_points" in q.context:
            # the held mug's ring threaded over the hook's peg, from the whole grounded sets
            from skills.hang_geometry import hang_keypoints, mug_handle, peg_geometry

            try:
                H = mug_handle(np.asarray(q.context["tool_points"]))
                P = peg_geometry(np.asarray(q.context["target_points"]))
            except (ValueError, IndexError):  # no ring or no peg in the points: the plain keypoints below
                H = None
            if H is not None:
                goals = hang_keypoints(H, P)  # (hole goal, yaw) per frame after the first
                path = np.zeros((T, 3))
                for t in range(1, T):
                    g, yaw = goals[min(len(goals) - 1, t - 1 + max(0, len(goals) - (T - 1)))]
                    rot[t] = Rotation.from_rotvec([0.0, 0.0, yaw]).as_matrix()
                    path[t] = g + rot[t] @ (ct - H.hole) - ct  # points p → goal + R (p − hole)
                return path, still, rot
        if q.op == "hang_on":
            peg = tgt[np.argmax(tgt @ np.r_[_toward_robot(cg)[:2], 0.0] + 0.5 * tgt[:, 2])]  # peg tip
            u = _toward_robot(cg)
            d = peg - ct
            kps = [zero, d + u * 0.08 + [0, 0, 0.03], d + [0, 0, 0.03], d - u * 0.03 - [0, 0, 0.0]]
            return _polyline(T, kps), still, rot
        if q.op == "pour":
            # lift straight up, carry the lip over the target (starting to tilt), tilt about the lip
            angle = np.radians(float(p.get("angle_deg", 110.0)))
            lip, goal, d = pour_lip(tool, tgt)
            axis = np.cross([0.0, 0.0, 1.0], d)  # z × d: tips the opening toward d
            path = np.zeros((T, 3))
            path[1:-2] = [0.0, 0.0, goal[2] - lip[2]]
            for t, frac in ((T - 2, 0.3), (T - 1, 1.0)):
                rot[t] = Rotation.from_rotvec(axis * angle * frac).as_matrix()
                path[t] = goal + rot[t] @ (ct - lip) - ct  # points p → goal + R (p − lip)
            return path, still, rot
        if q.op == "grasp":
            return still, still, rot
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
