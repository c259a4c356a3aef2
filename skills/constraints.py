"""What a held mechanism or a support lets the hand do with a prediction's waypoints.

Each constraint maps the waypoints `FollowWaypoints` derived from a flow prediction (T_world_ee per
frame) and the pose the prediction started from (`T0`, T_world_ee) to the waypoints the situation
allows; the flow still decides where the hand goes along the allowed motion. Here: the rules any op
may use (reach, a planar slide, a slide along a direction, a hinge's arc, a chain of constraints); the
aims of one op live in its module (hang_on's ring on the peg, cut's blade through the fruit).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

import numpy as np

from bridgeact.skills.poses import Z_UP, rotated_about

if TYPE_CHECKING:  # type hints only
    from bridgeact.geometry.articulation import Door

Constraint = Callable[[list[np.ndarray], np.ndarray], list[np.ndarray]]


def constrained(constrain: Constraint, waypoints: list[np.ndarray], T0: np.ndarray,
                reachable: Callable[[list[np.ndarray]], bool]) -> tuple[list[np.ndarray], bool]:
    """`constrain`'s waypoints → (waypoints, dropped): a relaxable constraint (an aim, a heading) whose
    waypoints the arm cannot follow, where it can follow the flow's own, is dropped for this prediction;
    a mechanism's (a door's arc, a drawer's plane) is kept — the held hand cannot leave it."""
    out = constrain(waypoints, T0)
    if getattr(constrain, "relaxable", False) and not reachable(out) and reachable(waypoints):
        return waypoints, True
    return out, False


def free_yaw(waypoints: list[np.ndarray], reachable: Callable[[list[np.ndarray]], bool],
             centre: Callable[[np.ndarray], np.ndarray]) -> tuple[list[np.ndarray], int | None]:
    """When the arm cannot follow the waypoints with the held object's predicted orientation (a side
    grasp carried across the table), turn the object about the vertical through its centre
    (`centre(T_world_ee)` → (3,)), ramped over the waypoints, by the smallest multiple of 20° the arm
    can follow → (waypoints, that turn in degrees; None: kept as they were)."""
    if reachable(waypoints):
        return waypoints, None
    n = len(waypoints)
    for deg in (d * s for d in range(20, 181, 20) for s in (1, -1)):
        turned = [rotated_about(W, Z_UP, np.radians(deg) * (k + 1) / n, centre(W)) for k, W in enumerate(waypoints)]
        if reachable(turned):
            return turned, deg
    return waypoints, None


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


@dataclass(frozen=True)
class PushAlong:
    """A push along a commanded horizontal direction (`read_u()` → (3,) world, or None: slide in the
    plane as the flow moves): each T_world_ee keeps T0's height and orientation and moves from T0 along
    it by as far as the flow's waypoint moved horizontally (the flow decides how far and when; the step's
    direction, which the flow's text does not carry, the way), never back behind T0."""

    read_u: Callable[[], np.ndarray | None]

    def __call__(self, waypoints: list[np.ndarray], T0: np.ndarray) -> list[np.ndarray]:
        u = self.read_u()
        if u is None or float(np.linalg.norm(u[:2])) < 1e-9:
            return slide_in_plane(waypoints, T0)
        u = np.array([u[0], u[1], 0.0]) / float(np.linalg.norm(u[:2]))
        out = []
        for W in waypoints:
            V = T0.copy()
            V[:3, 3] += u * float(np.linalg.norm(W[:2, 3] - T0[:2, 3]))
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
    step's `Door`, or None when none was seen: the waypoints are kept)."""

    read_door: Callable[[], "Door | None"]
    max_turn_rad: float
    is_arc = True  # FollowWaypoints IK-checks only an arc's first via point

    def __call__(self, waypoints: list[np.ndarray], T0: np.ndarray) -> list[np.ndarray]:
        door = self.read_door()
        if door is None:
            return waypoints
        h = door.hinge
        return about_hinge(waypoints, T0, np.asarray(h.point, float), np.asarray(h.axis, float), self.max_turn_rad)


@dataclass(frozen=True)
class Chain:
    """Constraints applied in order, each to the waypoints the one before allowed."""

    parts: tuple[Constraint, ...]

    @property
    def relaxable(self) -> bool:
        return all(getattr(c, "relaxable", False) for c in self.parts)

    def __call__(self, waypoints: list[np.ndarray], T0: np.ndarray) -> list[np.ndarray]:
        for c in self.parts:
            waypoints = c(waypoints, T0)
        return waypoints


def chained(parts: list[Constraint]) -> Constraint | None:
    """An op's switched-on constraints as one: None (none on), the one, or a `Chain` of them in order."""
    return None if not parts else parts[0] if len(parts) == 1 else Chain(tuple(parts))
