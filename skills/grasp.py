"""Grasp affordance: antipodal top-down grasps sampled on a grounded point cloud.

Works on the partial cloud a single RGB-D view gives. The grasp centre comes
from the region's top slab (rims and top faces are seen from the side-above
camera); for each candidate closing axis the two contacts are the region's
extreme points along that axis within the finger band, assuming the object is
symmetric about its centre where the view is one-sided. Candidates are scored
for antipodal contact (width fits the hand), clearance from other objects'
points (collision), reachability (IK through the robot interface) and wrist
comfort (yaw near the home yaw).

Frames: grasps are T_world_ee (TCP) with z pointing down (approach) and the
closing axis along the TCP y axis.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterator

import numpy as np
from scipy.spatial.transform import Rotation

from bridgeact.geometry.leaf import LEAF_TILT_MIN_RAD
from bridgeact.geometry.shapes import fit_circle
from bridgeact.skills.poses import interpolate

MAX_OPEN_M = 0.08
HANDLE_OPEN_M = 0.05  # opening around a handle bar: the back finger fits between the bar and the front
R_HOME = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])  # TCP z down, closing axis = −world y


@dataclass
class GraspCandidate:
    T_world_ee: np.ndarray  # (4, 4)
    width_m: float  # object width between the contacts
    score: float
    yaw_rad: float
    approach: np.ndarray | None = None  # (3,) world approach direction; None = straight down
    object_points: np.ndarray | None = None  # (N, 3) world points of the object as planned (held model)
    open_m: float = MAX_OPEN_M  # finger opening for the approach (handles: narrow, to fit behind the bar)
    pregrasp_m: float = 0.12  # how far the pregrasp backs off (handles: 10 cm, what their IK check asked)

    def pregrasp(self, d: float | None = None) -> np.ndarray:
        """T_world_ee backed off `d` (else `pregrasp_m`) against the approach direction."""
        d = self.pregrasp_m if d is None else d
        T = self.T_world_ee.copy()
        a = np.array([0.0, 0.0, -1.0]) if self.approach is None else self.approach
        T[:3, 3] -= a * d
        return T


@dataclass
class GraspConfig:
    n_yaw: int = 12
    finger_band_m: float = 0.012  # half-width of the finger pad band around the closing axis
    clearance_m: float = 0.005  # per side, beyond the object
    min_table_z: float = 0.015  # TCP must stay this far above the table
    depth_below_top_m: float = 0.03  # how far below the top the fingertips go
    collision_margin_m: float = 0.012

    def __post_init__(self) -> None:
        if self.n_yaw < 1:
            raise ValueError(f"`n_yaw` must be ≥ 1, got {self.n_yaw}")
        if not 0 < self.depth_below_top_m < 0.2:
            raise ValueError(f"`depth_below_top_m` must be in (0, 0.2), got {self.depth_below_top_m}")


def grasp_pose(center: np.ndarray, yaw: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("z", yaw).as_matrix() @ R_HOME
    T[:3, 3] = center
    return T


def sample_grasps(region_pts: np.ndarray, obstacles: np.ndarray, reachable: Callable[[np.ndarray], bool],
                  cfg: GraspConfig | None = None, top_z: float | None = None) -> list[GraspCandidate]:
    """region_pts (N, 3), obstacles (M, 3) world points of everything else → candidates, best first."""
    cfg = cfg or GraspConfig()
    top = float(np.percentile(region_pts[:, 2], 97)) if top_z is None else top_z
    slab = region_pts[region_pts[:, 2] > top - 0.012]
    c_xy = slab[:, :2].mean(axis=0) if len(slab) >= 5 else region_pts[:, :2].mean(axis=0)
    height = top - float(region_pts[:, 2].min())
    z = max(top - min(cfg.depth_below_top_m, 0.6 * max(height, 0.01)), cfg.min_table_z)
    band = region_pts[np.abs(region_pts[:, 2] - z) < 0.02]
    if len(band) < 5:
        band = region_pts
    out: list[GraspCandidate] = []
    for k in range(cfg.n_yaw):
        yaw = -np.pi / 2 + np.pi * k / cfg.n_yaw  # TCP yaw about world z, within ±90° of home
        axis = Rotation.from_euler("z", yaw).as_matrix() @ np.array([0.0, -1.0, 0.0])  # closing axis
        perp = np.array([-axis[1], axis[0], 0.0])
        rel = band[:, :2] - c_xy
        along, across = rel @ axis[:2], rel @ perp[:2]
        on_line = np.abs(across) < cfg.finger_band_m
        if on_line.sum() < 3:
            continue
        half = float(np.max(np.abs(along[on_line])))  # symmetric extent (partial view)
        width = 2 * half
        if width + 2 * cfg.clearance_m > MAX_OPEN_M:
            continue
        center = np.array([c_xy[0], c_xy[1], z])
        T = grasp_pose(center, yaw)
        # collision: obstacle points inside the volume the open fingers sweep down through
        if len(obstacles):
            o = obstacles - center
            o_al, o_ac = o @ axis, o @ perp
            hit = (np.abs(o_al) < MAX_OPEN_M / 2 + cfg.collision_margin_m) & \
                  (np.abs(o_ac) < 0.012 + cfg.collision_margin_m) & (o[:, 2] > -0.01) & (o[:, 2] < 0.15)
            if hit.any():
                continue
        g = _reachable_top_down(T, width, float(yaw), reachable)
        if g is None:
            continue
        # antipodal support: observed points near both contacts score higher
        near_pos = np.sum(on_line & (along > half - 0.01))
        near_neg = np.sum(on_line & (along < -half + 0.01))
        antipodal = min(near_pos, near_neg) / max(near_pos, near_neg, 1)
        comfort = 1.0 - abs(yaw) / np.pi
        g.score += 0.5 * antipodal + 0.3 * comfort + 0.2 * (1.0 - width / MAX_OPEN_M)
        out.append(g)
    out.sort(key=lambda g: -g.score)
    return out


TILTS_DEG = (20.0, 35.0)  # approach tilts tried where straight down is out of reach (near the base)


def _reachable_top_down(T: np.ndarray, width: float, yaw: float,
                        reachable: Callable[[np.ndarray], bool]) -> GraspCandidate | None:
    """The top-down grasp T (T_world_ee) if the arm reaches it and its pregrasp; else the same grasp
    with its approach tilted toward the robot's base by `TILTS_DEG` (the hand coming from farther out,
    its wrist less folded: an object close to the base, out of a straight-down reach), scored 1 lower
    per tilt so a straight-down grasp always ranks first; None where none is reached."""
    g = GraspCandidate(T, width, 0.0, yaw)
    if reachable(T) and reachable(g.pregrasp()):
        return g
    in_xy = -T[:2, 3] / max(float(np.linalg.norm(T[:2, 3])), 1e-6)  # toward the base, horizontal
    axis = np.cross([0.0, 0.0, -1.0], [in_xy[0], in_xy[1], 0.0])  # turns the approach toward in_xy
    for k, deg in enumerate(TILTS_DEG):
        Tt = T.copy()
        Tt[:3, :3] = Rotation.from_rotvec(axis * np.radians(deg)).as_matrix() @ T[:3, :3]
        g = GraspCandidate(Tt, width, -1.0 - k, yaw, approach=Tt[:3, 2].copy())
        if reachable(Tt) and reachable(g.pregrasp()):
            return g
    return None


def sample_rim_grasps(region_pts: np.ndarray, obstacles: np.ndarray, reachable: Callable[[np.ndarray], bool],
                      n_dirs: int = 16, wall_m: float = 0.006) -> list[GraspCandidate]:
    """Pinch the wall of an open container too wide for the hand (mugs, wide cups, bowls).

    The rim is a circle fitted to the region's top slab; each candidate puts one finger
    inside and one outside the wall at angle θ, closing radially. Directions where
    something sticks out past the rim (a mug's handle, a neighbour) are skipped.
    """
    top = float(np.percentile(region_pts[:, 2], 97))
    slab = region_pts[region_pts[:, 2] > top - 0.008]
    if len(slab) < 12:
        return []
    c, R = fit_circle(slab[:, :2])
    if not 0.02 < R < 0.12:
        return []
    r_all = np.linalg.norm(region_pts[:, :2] - c, axis=1)
    inside = region_pts[r_all < 0.5 * R]
    if len(inside) >= 5 and top - float(np.percentile(inside[:, 2], 50)) < 0.02:
        return []  # a solid top (no opening): not a rim
    ang_all = np.arctan2(region_pts[:, 1] - c[1], region_pts[:, 0] - c[0])
    sticking = ang_all[r_all > R + 0.012]  # angles where the region reaches past the rim (handle)
    z = max(top - 0.02, 0.015)
    out: list[GraspCandidate] = []
    for k in range(n_dirs):
        th = -np.pi + 2 * np.pi * k / n_dirs
        d = np.array([np.cos(th), np.sin(th), 0.0])  # radial, outward
        if len(sticking) and np.min(np.abs(np.angle(np.exp(1j * (sticking - th))))) < np.radians(40):
            continue
        centre = np.array([c[0] + d[0] * (R - wall_m / 2), c[1] + d[1] * (R - wall_m / 2), z])
        if len(obstacles):
            o = obstacles[:, :2] - centre[:2]
            if np.any((np.linalg.norm(o, axis=1) < 0.05) & (obstacles[:, 2] > 0.005)):
                continue
        # closing axis (TCP y) radial; TCP z down; yaw within ±90° of home (fingers are symmetric)
        yaw = float(np.arctan2(-d[0], d[1]))  # R_z(yaw) @ R_HOME maps TCP y (= −x_world at yaw 0) onto ±d
        yaw = (yaw + np.pi / 2) % np.pi - np.pi / 2
        T = grasp_pose(centre, yaw)
        if not reachable(T) or not reachable(_lifted(T, 0.12)):
            continue
        toward = -centre[:2] / max(float(np.linalg.norm(centre[:2])), 1e-6)
        score = 0.4 + 0.3 * (1.0 - abs(yaw) / np.pi) + 0.3 * float(d[:2] @ toward > 0)  # near side: seen wall
        out.append(GraspCandidate(T, wall_m, score, yaw, open_m=0.04))
    out.sort(key=lambda g: -g.score)
    return out


def _lifted(T: np.ndarray, dz: float) -> np.ndarray:
    T2 = T.copy()
    T2[2, 3] += dz
    return T2


def chain_reach(g: GraspCandidate, rest: list[np.ndarray], reachable_chain: Callable[[list[np.ndarray]], bool],
                T_now: np.ndarray | None = None) -> int:
    """How many of [pregrasp, grasp, *rest] (T_world_ee) the arm reaches in turn, IK seeded along the way
    (from the current T_world_ee `T_now` through interpolated poses, as the controller tracks); below 3:
    the grasp itself is out of reach."""
    lead = [] if T_now is None else interpolate(T_now, g.pregrasp(), 5)[:-1]
    chain = lead + [g.pregrasp(), g.T_world_ee] + rest
    n = next((m for m in range(2, len(chain) + 1) if not reachable_chain(chain[:m])), len(chain) + 1)
    return n - len(lead)


def pregrasp(T: np.ndarray, dz: float = 0.12) -> np.ndarray:
    return _lifted(T, dz)


def sample_handle_grasps(handle_pts: np.ndarray, reachable: Callable[[np.ndarray], bool],
                         standoff_m: float = 0.0, facing: np.ndarray | None = None,
                         along: Callable[[np.ndarray], float] | None = None,
                         door_normal: np.ndarray | None = None) -> list[GraspCandidate]:
    """Front grasps on a handle bar (N, 3): approach horizontally into the door (against `facing`,
    the way the door's front faces as grounded — a door swung open faces sideways — else away
    from the robot), fingers closing across the bar (vertical for a horizontal bar, horizontal
    for an upright one); a horizontal bar also from above — down along the door's leaf where
    `door_normal` (3,, the leaf's outward normal as seen) tilts down (a bottom-hinged door part
    open). Best first: reachable, then scored by the coming motion (`along`, e.g. a hinge's arc, in
    [0, 2]; else pulled toward / pushed away from the robot)."""
    if len(handle_pts) < 5:
        return []
    c = handle_pts.mean(axis=0)
    u = np.array([-c[0], -c[1], 0.0]) if facing is None else np.array([facing[0], facing[1], 0.0])
    u /= max(np.linalg.norm(u), 1e-6)  # out of the door front (toward the robot when closed)
    bar, u = handle_bar(handle_pts, u)

    def motion_score(T: np.ndarray) -> float:
        if along is not None:
            return along(T)
        score = 0.0
        for d in (0.06, 0.12, -0.06, -0.12):
            moved = T.copy()
            moved[:3, 3] += u * d
            score += 0.5 if reachable(moved) else 0.0
        return score

    out: list[GraspCandidate] = []
    for cand in _handle_candidates(bar, u, standoff_m, door_normal):
        if reachable(cand.T_world_ee) and reachable(cand.pregrasp()):
            cand.score += motion_score(cand.T_world_ee)
            out.append(cand)
    out.sort(key=lambda c: -c.score)
    return out


def handle_bar(handle_pts: np.ndarray, u: np.ndarray, depth_m: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
    """The bar of a grounded handle region (N, 3) whose door faces `u` (3,, unit, horizontal): the points
    within `depth_m` of its front-most along u (the region may take in its posts and the door front behind
    it); u then turned square to the bar's seen direction where it is horizontal (a region's facing is
    rough on a yawed front). → (bar points (M, 3), u (3,))."""
    def front(v: np.ndarray) -> np.ndarray:
        s = handle_pts @ v
        sel = handle_pts[s >= np.percentile(s, 99) - depth_m]
        return sel if len(sel) >= 5 else handle_pts[s >= np.percentile(s, 50) - 1e-4]

    bar = front(u)
    axis = np.linalg.svd(bar - bar.mean(axis=0), full_matrices=False)[2][0]
    if abs(axis[2]) < 0.5 and len(bar) >= 10:  # a horizontal bar: the door faces square to it
        v = np.cross([0.0, 0.0, 1.0], axis)
        v = np.array([v[0], v[1], 0.0]) / max(float(np.linalg.norm(v[:2])), 1e-6)
        v = v if v @ u > 0 else -v
        if v @ u > np.cos(np.radians(35.0)):
            u = v
            bar = front(u)
    return bar, u


def leaf_up(axis: np.ndarray, door_normal: np.ndarray | None) -> np.ndarray:
    """Up along a door's leaf (3,, unit) across a horizontal bar `axis` (3,): world up, or square to
    the bar within the leaf where `door_normal` (3,) tilts down by `LEAF_TILT_MIN_RAD` or more."""
    z = np.array([0.0, 0.0, 1.0])
    if door_normal is None or -float(door_normal[2]) < np.sin(LEAF_TILT_MIN_RAD):
        return z
    up = np.cross(axis, door_normal)
    up /= max(float(np.linalg.norm(up)), 1e-9)
    return up if up[2] > 0 else -up


def _handle_candidates(bar: np.ndarray, u: np.ndarray, standoff_m: float,
                       door_normal: np.ndarray | None = None) -> Iterator[GraspCandidate]:
    """Grasp poses on a handle bar (N, 3) whose door faces `u` (3,), in order: from above (a horizontal
    bar, fingers straddling it front and back; down along a tilted leaf, `leaf_up`), then from the
    front at pitches 0–70° down."""
    centre = bar.mean(axis=0)
    axis = np.linalg.svd(bar - centre, full_matrices=False)[2][0]  # bar direction
    if abs(axis[2]) < 0.5:
        up = leaf_up(axis, door_normal)
        top = float(np.percentile(bar @ up, 90))
        for sign in (1.0, -1.0):  # the hand either way round about its approach (the fingers are symmetric)
            y = sign * np.cross(axis, up)
            y /= max(np.linalg.norm(y), 1e-6)
            a = -up
            T = np.eye(4)
            T[:3, :3] = np.stack([np.cross(y, a), y, a], axis=1)
            T[:3, 3] = centre + up * (top - float(centre @ up))  # fingertips (11 mm past the TCP) about the bar's far face
            yield GraspCandidate(T, 0.02, 1.2 - (0.05 if sign < 0 else 0.0), 0.0, approach=a, open_m=HANDLE_OPEN_M,
                                 pregrasp_m=0.1)
    for pitch_deg in (0.0, 25.0, 45.0, 60.0, 70.0):  # horizontal, then tilted down: easier wrists for low handles
        p = np.radians(pitch_deg)
        a = -u * np.cos(p) + np.array([0.0, 0.0, -np.sin(p)])  # approach: away from the robot, into the handle
        y0 = np.cross(a, axis)
        if np.linalg.norm(y0) < 1e-3:
            continue
        for sign in (1.0, -1.0):
            y = sign * y0 / np.linalg.norm(y0)  # fingers close across the bar
            T = np.eye(4)
            T[:3, :3] = np.stack([np.cross(y, a), y, a], axis=1)
            T[:3, 3] = centre + a * standoff_m
            yield GraspCandidate(T, 0.02, 1.0 - pitch_deg / 100 - (0.05 if sign < 0 else 0.0), 0.0, approach=a,
                                 open_m=HANDLE_OPEN_M, pregrasp_m=0.1)
