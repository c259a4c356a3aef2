"""What a held mechanism or a support lets the hand do with a prediction's waypoints.

Each constraint maps the waypoints an ExecuteFlow derived from a flow prediction (T_world_ee per
frame) and the pose the prediction started from (`T0`, T_world_ee) to the waypoints the situation
allows; the flow still decides where the hand goes along the allowed motion.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from skills.poses import rotated_about

Constraint = Callable[[list[np.ndarray], np.ndarray], list[np.ndarray]]


def slide_in_plane(waypoints: list[np.ndarray], T0: np.ndarray) -> list[np.ndarray]:
    """Planar motion (a held drawer, a pushed object sliding on the table): each T_world_ee keeps T0's
    height and orientation and only the predicted horizontal motion (the demonstrations' let-go-and-lift
    at the end of a clip is not followed)."""
    out = []
    for W in waypoints:
        V = T0.copy()
        V[:2, 3] = W[:2, 3]
        out.append(V)
    return out


def about_hinge(waypoints: list[np.ndarray], T0: np.ndarray, point: np.ndarray, axis: np.ndarray,
                max_turn_rad: float) -> list[np.ndarray]:
    """A held door turns about its hinge line (`point`, unit `axis`): each waypoint becomes T0 turned
    about the line by the signed angle, about the axis, from T0's position to the waypoint's
    (both seen perpendicular to the axis), at most `max_turn_rad` either way."""
    def perp(v: np.ndarray) -> np.ndarray:
        return v - (v @ axis) * axis

    r0 = perp(T0[:3, 3] - point)
    if np.linalg.norm(r0) < 0.02:  # the hand on the hinge line: no arc to follow
        return waypoints
    out = []
    for W in waypoints:
        rk = perp(W[:3, 3] - point)
        phi = float(np.arctan2(axis @ np.cross(r0, rk), r0 @ rk)) if np.linalg.norm(rk) > 1e-6 else 0.0
        out.append(rotated_about(T0, axis, float(np.clip(phi, -max_turn_rad, max_turn_rad)), point))
    return out


@dataclass(frozen=True)
class DoorArc:
    """`about_hinge` with the hinge the step estimated from the grounded door (`read_door()` → the
    step's door state, or None when none was seen: the waypoints are kept)."""

    read_door: Callable[[], dict | None]
    max_turn_rad: float
    is_arc = True  # ExecuteFlow IK-checks only an arc's first via point

    def __call__(self, waypoints: list[np.ndarray], T0: np.ndarray) -> list[np.ndarray]:
        door = self.read_door()
        if door is None:
            return waypoints
        h = door["hinge"]
        return about_hinge(waypoints, T0, np.asarray(h.point, float), np.asarray(h.axis, float), self.max_turn_rad)


@dataclass(frozen=True)
class RingAlongPeg:
    """hang_on: a peg threads a handle ring only with the ring's hole along it. Each waypoint is turned
    about the vertical through the ring's hole (where the flow put it) by the yaw that lays the hole's
    axis along the peg, ramped over the prediction's waypoints: the flow decides where the ring goes,
    the peg its heading. Both from the camera: `read_mug(T_world_ee)` → the held mug's points (N, 3)
    with the hand at that pose (the grasp-time model), `read_peg()` → the hook's points (M, 3); either
    None: the waypoints are kept."""

    read_mug: Callable[[np.ndarray], np.ndarray | None]
    read_peg: Callable[[], np.ndarray | None]
    max_turn_rad: float = np.radians(45.0)  # per prediction, either way

    def __call__(self, waypoints: list[np.ndarray], T0: np.ndarray) -> list[np.ndarray]:
        from skills.hang_geometry import mug_handle, peg_geometry, turn_to_peg
        from skills.poses import Z_UP

        mug, hook = self.read_mug(T0), self.read_peg()
        if mug is None or hook is None or not waypoints:
            return waypoints
        try:
            H, P = mug_handle(mug), peg_geometry(hook)
        except ValueError:  # no rim or no peg in the points: nothing to align
            return waypoints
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
