"""Hinged doors from observation: door plane, hinge line, opening angle, arc keypoints.

Everything is estimated from grounded points alone (world frame, metres): the whole
object's points (carcass + door + handle, as the `rgbd`/`oracle` grounders return them)
and the handle position (the grasp centre: the finger pads' centroid while it is held).

- the door is the plane standing 3.5–9 cm behind the handle (bars stand off the door on posts);
- the hinge is the door's edge opposite the handle: a vertical edge when the handle sits near a
  side edge (cabinet), the bottom edge when it sits near the top edge (oven);
- the opening angle is the door normal's turn from the carcass front (the face of the carcass's
  top rectangle that faces the robot);
- arc keypoints rotate the handle (and the hand) about the hinge line.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from bridgeact.geometry.leaf import tilted_leaf, unit

DOOR_RANGE_RAD = np.pi / 2  # prior: a hinged door's travel is a quarter turn (fractions are of it)


@dataclass
class Hinge:
    point: np.ndarray  # (3,) a point on the hinge line, level with the handle's projection
    axis: np.ndarray  # (3,) unit hinge direction
    normal: np.ndarray  # (3,) unit door normal, pointing from the door toward the handle (outward)
    kind: str  # "side" | "bottom"
    radius: float  # handle distance from the hinge line


def door_plane(pts: np.ndarray, handle: np.ndarray, rng: np.random.Generator | None = None,
               iters: int = 300, tol_m: float = 0.006) -> tuple[np.ndarray, float, np.ndarray] | None:
    """RANSAC plane n·x = d among `pts` (N, 3) near `handle` (3,) with the handle 3.5–9 cm in front.

    → (n (3,) pointing toward the handle, d, inlier mask (N,)), or None.
    """
    rng = rng or np.random.default_rng(0)
    r = np.linalg.norm(pts - handle, axis=1)
    cand = pts[(r > 0.04) & (r < 0.5)]
    if len(cand) < 30:
        return None
    best, best_n = None, 0
    for _ in range(iters):
        a, b, c = cand[rng.choice(len(cand), 3, replace=False)]
        n = np.cross(b - a, c - a)
        if np.linalg.norm(n) < 1e-6:
            continue
        n = unit(n)
        d = float(n @ a)
        off = float(n @ handle) - d
        if off < 0:
            n, d, off = -n, -d, -off
        if not 0.035 < off < 0.09:
            continue
        inl = np.abs(cand @ n - d) < tol_m
        # the door is under the handle: its inliers must reach the handle's foot point
        foot = handle - off * n
        if not np.any(np.linalg.norm(cand[inl] - foot, axis=1) < 0.12):
            continue
        k = int(inl.sum())
        if k > best_n:
            best, best_n = (n, d), k
    if best is None:
        return None
    n, d = best
    # refine on the inliers (least squares), keep the orientation
    inl = (np.abs(pts @ n - d) < tol_m) & (np.linalg.norm(pts - handle, axis=1) < 0.6)
    P = pts[inl]
    c = P.mean(0)
    n2 = np.linalg.svd(P - c, full_matrices=False)[2][2]
    n2 = n2 if n2 @ n > 0 else -n2
    return n2, float(n2 @ c), np.abs(pts @ n2 - float(n2 @ c)) < tol_m


def _reach(s: np.ndarray, s0: float, sign: float, gap_m: float = 0.08) -> float:
    """Walk from s0 along sign·s over the 1-D samples `s`; → the last coordinate before a gap > gap_m."""
    v = np.sort(sign * (s - s0))
    v = v[v >= -0.02]
    if len(v) == 0:
        return s0
    far = 0.0
    for x in v:
        if x - far > gap_m:
            break
        far = max(far, x)
    return s0 + sign * far


def estimate_hinge(pts: np.ndarray, handle: np.ndarray) -> Hinge | None:
    """Object points (N, 3) and handle position (3,) → the door's hinge line, or None."""
    fit = door_plane(pts, handle)
    if fit is None:
        return None
    n, d, inl = fit
    h = np.cross([0.0, 0.0, 1.0], n)
    h = unit(h) if np.linalg.norm(h) > 0.2 else np.array([0.0, 1.0, 0.0])  # in-plane, horizontal
    v = unit(np.cross(n, h))  # in-plane, "up" along the door
    if v[2] < 0:
        v = -v
    P = pts[inl]
    foot = handle - (float(n @ handle) - d) * n
    sh, sv = (P - foot) @ h, (P - foot) @ v
    band_h, band_v = np.abs(sv) < 0.08, np.abs(sh) < 0.08  # strips through the handle's foot
    if band_h.sum() < 10 or band_v.sum() < 10:
        return None
    left, right = _reach(sh[band_h], 0.0, -1.0), _reach(sh[band_h], 0.0, 1.0)
    low, top = _reach(sv[band_v], 0.0, -1.0), _reach(sv[band_v], 0.0, 1.0)
    near_side, near_top = min(-left, right), top
    if near_side < near_top:  # the handle sits by a side edge: hinged on the other side
        e = left if -left > right else right
        point, axis, kind = foot + h * e, np.array([0.0, 0.0, 1.0]) if abs(v[2]) > 0.9 else v, "side"
    else:  # by the top edge: hinged at the bottom
        point, axis, kind = foot + v * low, h, "bottom"
    point = point + axis * float((handle - point) @ axis)  # level with the handle
    return Hinge(point, unit(axis), n, kind, float(np.linalg.norm((handle - point) - axis * ((handle - point) @ axis))))


def carcass_front(pts: np.ndarray, door_inliers: np.ndarray) -> np.ndarray | None:
    """Unit horizontal outward normal (3,) of the carcass front (the door's points left out).

    A box's vertical faces share one yaw modulo 90°: the peak of the local surface normals'
    horizontal directions (mod 90°); the front is the one of the four faces facing the robot
    base at the origin.
    """
    import open3d as o3d

    rest = pts[~door_inliers]
    if len(rest) < 30:
        return None
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(rest.astype(np.float64)))
    pc.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=0.02, max_nn=20))
    nr = np.asarray(pc.normals)
    side = nr[np.abs(nr[:, 2]) < 0.2]
    if len(side) < 20:
        return None
    yaw4 = np.mod(4.0 * np.arctan2(side[:, 1], side[:, 0]), 2 * np.pi)  # the 4-fold symmetric angle
    hist, edges = np.histogram(yaw4, bins=72, range=(0.0, 2 * np.pi))
    k = int(np.argmax(hist + np.roll(hist, 1) + np.roll(hist, -1)))
    sel = np.abs(np.angle(np.exp(1j * (yaw4 - (edges[k] + edges[k + 1]) / 2)))) < np.radians(20)
    yaw = float(np.angle(np.mean(np.exp(1j * yaw4[sel])))) / 4.0
    c = rest.mean(0)
    toward = unit(np.array([-c[0], -c[1], 0.0]))
    cands = [np.array([np.cos(yaw + q), np.sin(yaw + q), 0.0]) for q in np.arange(4) * np.pi / 2]
    return max(cands, key=lambda x: float(x @ toward))


def opening_angle(hinge: Hinge, front: np.ndarray) -> float:
    """The door normal's turn (rad, ≥ 0) from the closed door's normal (the carcass front's, the
    bottom-hinged door's tilted down about the hinge by its opening)."""
    a = hinge.axis
    n0 = unit(front - a * float(front @ a))
    n1 = unit(hinge.normal - a * float(hinge.normal @ a))
    return float(np.arccos(np.clip(n0 @ n1, -1.0, 1.0)))


def arc_frames(handle: np.ndarray, hinge: Hinge, angle_rad: float, n_frames: int,
               opening: bool) -> tuple[np.ndarray, np.ndarray]:
    """The handle turned about the hinge by up to `angle_rad` (outward if `opening`, else inward).

    → (positions (T, 3) of `handle`, rotations (T, 3, 3)); frame 0 is the start.
    """
    a, r = hinge.axis, handle - hinge.point
    tangent = np.cross(a, r)
    sign = 1.0 if (tangent @ hinge.normal > 0) == opening else -1.0
    pos, rot = np.zeros((n_frames, 3)), np.zeros((n_frames, 3, 3))
    for t in range(n_frames):
        R = Rotation.from_rotvec(a * sign * angle_rad * t / max(n_frames - 1, 1)).as_matrix()
        pos[t], rot[t] = hinge.point + R @ r, R
    return pos, rot


MAX_TURN_RAD = np.radians(35.0)  # one prediction turns the door at most this far
ARC_STEP_RAD = np.radians(4.0)  # arc frames this far apart: the arm's IK tracks small turns
PRISMATIC_WORDS = ("drawer",)  # furniture that slides rather than swings


def is_hinged(text: str) -> bool:
    """Whether the prompt's object swings on a hinge (doors: cabinet, oven) rather than slides."""
    return not any(w in text.lower() for w in PRISMATIC_WORDS)


def door_state(pts: np.ndarray, handle: np.ndarray) -> tuple[Hinge, float] | None:
    """Object points (N, 3), handle (3,) → (hinge, opening angle rad), or None when no door is seen.
    A front leaf tilted down (`tilted_leaf`) is a bottom-hinged door open by its tilt, hinged at its
    seen bottom edge; else the door is the plane behind the handle (`estimate_hinge`)."""
    leaf = tilted_leaf(pts)
    if leaf is not None:
        foot = handle - (float(leaf.n @ handle) - leaf.face) * leaf.n
        point = foot + leaf.up * (float(np.percentile(leaf.points @ leaf.up, 2)) - float(foot @ leaf.up))
        rel = handle - point
        radius = float(np.linalg.norm(rel - leaf.axis * float(rel @ leaf.axis)))
        return Hinge(point, leaf.axis, leaf.n, "bottom", radius), leaf.tilt
    hinge = estimate_hinge(pts, handle)
    if hinge is None:
        return None
    fit = door_plane(pts, handle)
    front = carcass_front(pts, fit[2]) if fit is not None else None
    if front is None:  # no carcass face seen: the prior that furniture faces the robot base
        front = np.array([-hinge.point[0], -hinge.point[1], 0.0])
        front = unit(front) if np.linalg.norm(front) > 1e-6 else np.array([-1.0, 0.0, 0.0])
    return hinge, opening_angle(hinge, front)


def door_turn(op: str, fraction: float, angle: float) -> float:
    """How far (rad, > 0) one prediction turns a door now open by `angle` toward `fraction` of its
    range: opening to the fraction (a little past it), closing to 5 % short of it (shut)."""
    goal = (fraction + 0.02) * DOOR_RANGE_RAD if op == "open" else max(0.0, fraction - 0.05) * DOOR_RANGE_RAD
    need = goal - angle if op == "open" else angle - goal
    return float(np.clip(need, np.radians(5.0), MAX_TURN_RAD))


def turned_pose(T_world_ee: np.ndarray, hinge: Hinge, angle_rad: float, opening: bool) -> np.ndarray:
    """T_world_ee carried `angle_rad` about the hinge line with the door (outward if `opening`)."""
    pos, rot = arc_frames(T_world_ee[:3, 3], hinge, angle_rad, 2, opening)
    out = T_world_ee.copy()
    out[:3, :3] = rot[1] @ T_world_ee[:3, :3]
    out[:3, 3] = pos[1]
    return out


def opening_sign(handle: np.ndarray, hinge: Hinge) -> float:
    """±1: the sense of rotation about hinge.axis that swings the door open (the handle outward)."""
    return 1.0 if np.cross(hinge.axis, handle - hinge.point) @ hinge.normal > 0 else -1.0


@dataclass
class Door:
    """A hinged door as estimated at a step's first prediction: its hinge, the opening angle then
    (`angle0`, rad), the sense that opens it (`sign`: opening_sign) and the held hand's rotation then
    (`R0`: T_world_ee's rotation)."""

    hinge: Hinge
    angle0: float
    sign: float
    R0: np.ndarray  # (3, 3)


def door_angle_now(door: Door, R_world_ee: np.ndarray) -> float:
    """The door's opening angle (rad) now: the angle seen at the step's start plus the held hand's
    turn about the hinge since then (the grasp is rigid on the handle)."""
    a = door.hinge.axis
    rv = Rotation.from_matrix(R_world_ee @ door.R0.T).as_rotvec()
    return float(door.angle0 + door.sign * (rv @ a))


# --- bottom-hinged doors past the arm's reach: let go, push the rest of the arc down -----------

BOTTOM_PULL_FRACTION = 0.33  # prior: a grasp on a bottom-hinged door's bar follows ~30° of its arc
LEAF_THICKNESS_M = 0.016  # prior: a door leaf's thickness (the inner face lies this far behind the outer)


def door_top_edge(pts: np.ndarray, hinge: Hinge, toward: np.ndarray,
                  window_rad: tuple[float, float] = (-0.6, 0.25)) -> tuple[np.ndarray, float, float] | None:
    """A bottom-hinged door's top edge among object points (N, 3, world), looking in a wedge about
    the hinge line around the direction of `toward` (3,; e.g. the handle let go of): the top edge
    faces the camera where the door's faces are seen edge-on. `window_rad`: the wedge, in the
    opening sense (negative: toward closed) from `toward`'s direction.

    → (unit door direction u (3,) from the hinge line to the top edge, the edge's distance from the
    hinge line, the door's tilt from upright (rad) = its opening angle), or None."""
    a = hinge.axis
    rel = pts - hinge.point
    along = rel @ a
    perp = rel - along[:, None] * a
    r = np.linalg.norm(perp, axis=1)
    t = toward - hinge.point
    t = unit(t - a * float(t @ a))
    up = unit(np.array([0.0, 0.0, 1.0]) - a * a[2])
    sgn = 1.0 if float(np.cross(up, t) @ a) >= 0 else -1.0  # the opening sense: from upright toward `toward`
    ang = np.arctan2((np.cross(t, perp) @ a) * sgn, perp @ t)  # signed from `toward`, + = further open
    strip = np.abs(along - float((toward - hinge.point) @ a)) < 0.08
    sel = strip & (r > 0.06) & (r < 0.6) & (ang > window_rad[0]) & (ang < window_rad[1])
    if sel.sum() < 10:
        return None
    edge = float(np.percentile(r[sel], 98))
    rim = sel & (r > edge - 0.02)
    u = unit(perp[rim].mean(axis=0))
    return u, edge, float(np.arccos(np.clip(u @ up, -1.0, 1.0)))


def push_contact(pts: np.ndarray, toward: np.ndarray, hinge: Hinge,
                 below_edge_m: float = 0.03) -> tuple[np.ndarray, np.ndarray, float] | None:
    """A bottom-hinged door let go of, part open: object points (N, 3, world) and the let-go handle
    (3,) → (fingertip contact (3,) just off the door's inner (upper) face, `below_edge_m` short of
    its top edge level with the handle; the inner face's outward normal (3,); the door's opening
    angle (rad) seen), or None (no top edge seen)."""
    seen = door_top_edge(pts, hinge, toward)
    if seen is None:
        return None
    u, edge, angle = seen
    w = unit(np.cross(hinge.axis, u))
    w = w if w[2] > 0 else -w  # the inner face faces up on an opened bottom-hinged door
    base = hinge.point + hinge.axis * float((toward - hinge.point) @ hinge.axis)
    # the edge points lie mid-leaf: the inner face is half the leaf's thickness above them
    contact = base + u * (edge - below_edge_m) + w * (LEAF_THICKNESS_M / 2 + 0.004)
    return contact, w, angle


def push_keypoints(contact: np.ndarray, face_normal: np.ndarray, hinge: Hinge, sign: float, turn_rad: float,
                   press_m: float = 0.008, clearance_m: float = 0.08) -> list[np.ndarray]:
    """Fingertip keypoints (each (3,), world) pushing a door down its arc from `contact`: above
    it, on it, then pressed `press_m` into the face and carried `turn_rad` about the hinge line in
    ARC_STEP_RAD steps (`sign`: the opening sense about hinge.axis, as `opening_sign`)."""
    r = contact - face_normal * press_m - hinge.point
    n = max(1, int(np.ceil(turn_rad / ARC_STEP_RAD)))
    arc = [hinge.point + Rotation.from_rotvec(hinge.axis * sign * turn_rad * k / n).as_matrix() @ r
           for k in range(1, n + 1)]
    return [contact + np.array([0.0, 0.0, clearance_m]), contact, *arc]
