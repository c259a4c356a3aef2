"""Whether the Franka's hand, at a top-down pose, stays clear of the objects around (pure numpy).

The hand is two boxes in the TCP frame (x across the fingers' faces, y the closing axis, z the
approach): the palm, 22 cm along the closing axis, from 4 to 14 cm behind the TCP; and the two
fingers at the opening's half width. Obstacles are upright boxes (centre xy, half extents xy, top z),
an object's AABB in the simulator or its footprint in the generator. The scripted demonstrator picks
the yaw of a free-yaw top-down pose (press, a round object's top grasp) with `first_clear_yaw`; the
generator's reachability check uses the same rule.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

PALM_HALF = (0.04, 0.11)  # half extents across the faces, along the closing axis (m)
PALM_Z = (0.04, 0.14)  # behind the TCP along the approach (m)
FINGER_HALF = (0.012, 0.012)
FINGER_Z = (-0.012, 0.045)
MARGIN_M = 0.008

Box = tuple[float, float, float, float, float]  # (cx, cy, half_x, half_y, top_z), world frame, axis-aligned


def _rect_hits(c: np.ndarray, axes: np.ndarray, half: Sequence[float], box: Box) -> bool:
    """A rotated rectangle (centre c, unit axes (2, 2), half extents) against an axis-aligned box,
    by separating axes."""
    bc = np.array(box[:2])
    bh = np.array(box[2:4]) + MARGIN_M
    d = bc - c
    for k in range(2):  # the box's axes (world x, y)
        r = abs(axes[0, k]) * half[0] + abs(axes[1, k]) * half[1]
        if abs(d[k]) > bh[k] + r:
            return False
    for j in range(2):  # the rectangle's axes
        r = bh[0] * abs(axes[j, 0]) + bh[1] * abs(axes[j, 1])
        if abs(d @ axes[j]) > half[j] + r:
            return False
    return True


def hand_hits(pos: np.ndarray, closing_yaw: float, boxes: Sequence[Box], opening_m: float = 0.0) -> bool:
    """Whether the hand at a top-down TCP position, closing along `closing_yaw`, overlaps an obstacle."""
    y_ax = np.array([np.cos(closing_yaw), np.sin(closing_yaw)])
    axes = np.stack([np.array([y_ax[1], -y_ax[0]]), y_ax])  # rows: across the faces, closing
    parts = [(np.asarray(pos[:2], float), PALM_HALF, PALM_Z)]
    for s in (1.0, -1.0):
        parts.append((np.asarray(pos[:2], float) + s * (opening_m / 2 + FINGER_HALF[1]) * y_ax, FINGER_HALF,
                      FINGER_Z))
    for box in boxes:
        for c, half, (z0, _) in parts:
            if pos[2] + z0 < box[4] + MARGIN_M and _rect_hits(c, axes, half, box):
                return True
    return False


def first_clear_yaw(pos: np.ndarray, yaws: Sequence[float], boxes: Sequence[Box], opening_m: float = 0.0) -> float:
    """The first of `yaws` whose hand stays clear (the first one if none does)."""
    for y in yaws:
        if not hand_hits(pos, y, boxes, opening_m):
            return float(y)
    return float(yaws[0])
