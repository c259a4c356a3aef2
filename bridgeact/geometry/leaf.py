"""A bottom-hinged door swung part open (an oven's): its leaf tilts down and the handle bar hangs under
the leaf's top edge, out of a camera's view from above — the leaf from the object's points, the bar
placed from it by two priors (world frame, metres)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def unit(v: np.ndarray) -> np.ndarray:
    """v / |v| (a zero vector stays near zero)."""
    return v / max(float(np.linalg.norm(v)), 1e-9)


LEAF_TILT_MIN_RAD = np.radians(15.0)  # a front tilted less than this below level is upright (closed, or side-hinged)
BAR_OFF_LEAF_M = 0.075  # prior: a bar's centre stands this far off the leaf face seen from above-front
BAR_BELOW_TOP_M = 0.035  # prior: a bar's centre lies this far below the leaf's top edge, along the leaf


def door_face_normal(pts: np.ndarray, toward: np.ndarray, bin_m: float = 0.005, depth_m: float = 0.12,
                     tilts_deg: tuple[float, ...] = tuple(np.arange(0.0, 62.6, 2.5)),
                     turns_deg: tuple[float, ...] = tuple(range(-30, 35, 5)),
                     span_m: float = 0.08) -> tuple[np.ndarray, float, float]:
    """The outward normal of the largest face at the front of an object's points (N, 3, world):
    among directions turned up to ±30° about the vertical from `toward` (3,, horizontal: the way the
    front faces as seen) and tilted 0–62.5° down, the one along which the front `depth_m` of the points
    stacks the most of all its points into one `bin_m` slab that spans `span_m` or more both ways
    within it (a door leaf seen face-on, not an edge). A bottom-hinged door opened by θ faces θ down;
    a closed door or a side-hinged one faces level.
    → (unit normal n (3,), its tilt below level (rad), the face's offset n·x (m))."""
    t = np.array([toward[0], toward[1], 0.0])
    base = float(np.arctan2(t[1], t[0]))
    c = pts.mean(axis=0)
    nb = int(round(depth_m / bin_m))
    scored = []
    for tilt in np.radians(tilts_deg):
        for turn in np.radians(turns_deg):
            n = np.array([np.cos(base + turn) * np.cos(tilt), np.sin(base + turn) * np.cos(tilt), -np.sin(tilt)])
            s = (pts - c) @ n
            top = float(s.max())
            counts = np.histogram(s, bins=nb, range=(top - depth_m, top))[0]
            k = int(counts.argmax())
            scored.append((float(counts[k]) / len(pts), n, float(tilt), top - depth_m + (k + 0.5) * bin_m))
    scored.sort(key=lambda x: -x[0])
    for _, n, tilt, off in scored:
        slab = pts[np.abs((pts - c) @ n - off) < bin_m]
        if len(slab) < 20:
            continue
        side = unit(np.cross([0.0, 0.0, 1.0], n))
        up = np.cross(n, side)
        if np.ptp(slab @ side) >= span_m and np.ptp(slab @ up) >= span_m:
            return n, tilt, float(n @ c) + off
    n = unit(t)
    return n, 0.0, float(np.max(pts @ n))


@dataclass
class Leaf:
    """A door leaf tilted down at an object's front (world frame): its outward normal `n`, the tilt
    below level (rad: a bottom-hinged door's opening angle), the face's offset `face` (n·x), the
    horizontal hinge direction `axis` and `up` along the leaf (square to both), and its points."""

    n: np.ndarray
    tilt: float
    face: float
    axis: np.ndarray
    up: np.ndarray
    points: np.ndarray


def tilted_leaf(pts: np.ndarray) -> Leaf | None:
    """The object's (N, 3, world) front face where it tilts down by `LEAF_TILT_MIN_RAD` or more (a
    bottom-hinged door part open, `door_face_normal`), else None."""
    c = pts.mean(axis=0)
    n, tilt, face = door_face_normal(pts, -c)
    if tilt < LEAF_TILT_MIN_RAD:
        return None
    axis = unit(np.cross([0.0, 0.0, 1.0], n))
    up = np.cross(n, axis)
    up = up if up[2] > 0 else -up
    leaf = pts[np.abs(pts @ n - face) < 0.01]
    return Leaf(n, tilt, face, axis, up, leaf) if len(leaf) >= 20 else None


def leaf_bar(pts: np.ndarray, camera: np.ndarray, width_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The handle bar of a bottom-hinged door swung part open, from the object's points (N, 3, world)
    alone: the bar hangs under the tilted leaf, out of a camera's view from above. The leaf is the
    front face tilted down (`door_face_normal`); the bar lies `BAR_BELOW_TOP_M` below the leaf's seen
    top edge and `BAR_OFF_LEAF_M` out from its face, centred on the object's width — its seen span
    along the hinge, or the end nearer the `camera` (3,) plus half the type's `width_m` where the far
    part is hidden. → (bar centre (3,), bar axis (3,, horizontal), leaf normal n (3,, outward)) or None
    where the front is not a tilted leaf."""
    leaf = tilted_leaf(pts)
    if leaf is None:
        return None
    axis, up, n, face = leaf.axis, leaf.up, leaf.n, leaf.face
    top = float(np.percentile(leaf.points @ up, 98))
    c = pts.mean(axis=0)
    lo, hi = (float(v) for v in np.percentile(pts @ axis, [1, 99]))
    if hi - lo >= 0.9 * width_m:
        mid = 0.5 * (lo + hi)
    else:  # the far part of the width is hidden: from the seen end nearer the camera
        mid = lo + 0.5 * width_m if (camera - c) @ axis < 0 else hi - 0.5 * width_m
    centre = mid * axis + (top - BAR_BELOW_TOP_M) * up + (face + BAR_OFF_LEAF_M) * n
    return centre, axis, n
