"""Where the parts of a generated scene's objects are, from their specs alone (no simulator): the
furniture's handle, hinge and slide at a joint fraction (runtime/furniture.py's construction), an
object's height, the hook's peg, the knife's blade, the mug's handle ring. The reachability check
(runtime/generate/reach.py) builds the scripted demonstrator's key poses on these;
tests/test_generate.py holds them against the simulator's own frames.

Frames: 4×4 world poses; an object's local frame has its origin at the bottom centre, front at −x.
"""
from __future__ import annotations

import math

import numpy as np

from bridgeact.runtime.furniture import PEG_HALF, STANDOFF, STOPPER_H
from bridgeact.runtime.props import KNIFE_HANDLE_FRACTION, fruit_points
from bridgeact.spec import ObjectSpec

FURNITURE_TYPES = ("oven", "cabinet", "drawer")
OVEN_FLOOR, CABINET_FLOOR, DRAWER_FLOOR = 0.03, 0.02, 0.02
HOOK_POST = 0.0125


def rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    return T


def ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    T = np.eye(4)
    T[0, 0], T[0, 2], T[2, 0], T[2, 2] = c, s, -s, c
    return T


def tr(x: float, y: float, z: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def base(o: ObjectSpec, xy: tuple[float, float] | None = None) -> np.ndarray:
    x, y = xy if xy is not None else o.position[:2]
    return tr(x, y, o.position[2]) @ rz(math.radians(o.yaw_deg))


def drawer_travel(o: ObjectSpec) -> float:
    return min(0.2, 0.75 * o.size["x"])


def joint_range(o: ObjectSpec) -> tuple[float, float]:
    return {"oven": (0.0, -math.pi / 2), "cabinet": (0.0, math.pi / 2), "drawer": (0.0, drawer_travel(o))}[o.type]


def moving_frame(o: ObjectSpec, f: float) -> np.ndarray:
    """The door's (hinge) or the drawer's link frame at joint fraction f."""
    X, Y = o.size["x"], o.size["y"]
    lo, hi = joint_range(o)
    q = lo + f * (hi - lo)
    if o.type == "oven":
        return base(o) @ tr(-X / 2 - 0.01, 0, OVEN_FLOOR) @ ry(q)
    if o.type == "cabinet":
        return base(o) @ tr(-X / 2 - 0.01, -Y / 2 + 0.005, 0) @ rz(q)
    return base(o) @ tr(-X / 2 - 0.01 - q, 0, DRAWER_FLOOR)


def handle_frame(o: ObjectSpec, f: float) -> np.ndarray:
    """The handle's link frame (x into the front, bar along y: oven, drawer; along z: cabinet)."""
    Y, Z = o.size["y"], o.size["z"]
    if o.type == "oven":
        hd = Z - OVEN_FLOOR - 0.005
        local = tr(-0.01 - STANDOFF, 0, hd - 0.035)
    elif o.type == "cabinet":
        local = tr(-0.01 - STANDOFF, (Y - 0.01) - 0.035, min(0.55 * Z, 0.22))
    else:
        hf = Z - DRAWER_FLOOR - 0.005
        local = tr(-0.01 - STANDOFF, 0, hf - 0.035)
    return moving_frame(o, f) @ local


def hinge(o: ObjectSpec) -> tuple[np.ndarray, np.ndarray]:
    """(a point on the hinge axis, its unit direction) of a door; for a drawer, (its front, the slide
    direction out of the carcass)."""
    M = moving_frame(o, 0.0)
    if o.type == "oven":
        return M[:3, 3], M[:3, 1]
    if o.type == "cabinet":
        return M[:3, 3], M[:3, 2]
    return M[:3, 3], -base(o)[:3, 0]


def oven_door_height(o: ObjectSpec) -> float:
    return o.size["z"] - OVEN_FLOOR - 0.005


def drawer_tray(o: ObjectSpec, f: float) -> tuple[np.ndarray, float, float, float]:
    """(world centre of the tray's floor part that is out of the carcass at fraction f, its half depth
    along the slide, its half width, the floor's top z)."""
    d = o.size["x"] - 0.04
    out = min(d, drawer_travel(o) * f)
    M = moving_frame(o, f)
    c = M @ np.array([0.01 + out / 2, 0.0, 0.0, 1.0])
    wi = o.size["y"] - 2 * 0.015 - 0.01
    return c[:3], out / 2, wi / 2 - 0.008, DRAWER_FLOOR + 0.01


def height(o: ObjectSpec) -> float:
    s = o.size
    if o.type in ("cup", "mug", "bowl", "bottle", "plate", "button"):
        return s["height"]
    if o.type in ("block", "basket", "oven", "cabinet", "drawer"):
        return s["z"]
    if o.type == "knife":
        return s["blade_height"]
    if o.type == "hook":
        return s["height"]
    pts = fruit_points(o.shape or "apple", s["radius"])  # the fruit's own surface points
    return float(pts[:, 2].max() - pts[:, 2].min())


def top_width(o: ObjectSpec) -> float:
    """The object's width a top-down grasp closes across (m)."""
    s = o.size
    if o.type == "block":
        return min(s["x"], s["y"])
    if o.type == "fruit":
        return 0.9 * s["radius"] if o.shape == "banana" else 2 * s["radius"]
    if "radius" in s:
        return 2 * s["radius"]
    return 0.022  # knife handle


def box(o: ObjectSpec, xy: tuple[float, float] | None = None) -> tuple[float, float, float, float, float]:
    """The object's upright bounding box (cx, cy, half_x, half_y, top_z), as runtime/scripted/clearance.py
    takes obstacles (round objects by their footprint radius, a mug's with its handle)."""
    x, y = xy if xy is not None else o.position[:2]
    s = o.size
    if "x" in s and "y" in s:
        yaw = math.radians(o.yaw_deg)
        hx, hy = s["x"] / 2, s["y"] / 2
        ax = abs(hx * math.cos(yaw)) + abs(hy * math.sin(yaw))
        ay = abs(hx * math.sin(yaw)) + abs(hy * math.cos(yaw))
        return float(x), float(y), ax, ay, height(o)
    from bridgeact.spec import footprint_radius

    r = footprint_radius(o.type, s)
    return float(x), float(y), r, r, height(o)


def particle_capacity(type_: str, size: dict[str, float], fill: float = 1.0) -> int:
    """How many water particles runtime/props.add_particles stacks in a container up to `fill` of its
    height (its grid per layer × the layers that fit)."""
    from bridgeact.runtime.props import PARTICLE_R

    step = 2 * PARTICLE_R * 1.05
    if type_ == "basket":
        nx = len(np.arange(-(size["x"] / 2 - size["wall"] - PARTICLE_R), size["x"] / 2 - size["wall"] - PARTICLE_R
                           + 1e-9, step))
        ny = len(np.arange(-(size["y"] / 2 - size["wall"] - PARTICLE_R), size["y"] / 2 - size["wall"] - PARTICLE_R
                           + 1e-9, step))
        per_layer, h = nx * ny, size["z"]
    else:
        lim = size["radius"] - size["wall"] - PARTICLE_R - 0.001
        g = np.arange(-lim, lim + 1e-9, step)
        per_layer, h = max(1, sum(1 for u in g for v in g if u * u + v * v <= lim * lim)), size["height"]
    layers = int((fill * h - 0.008 - PARTICLE_R) // step) + 1
    return max(0, per_layer * layers)


def peg(o: ObjectSpec) -> tuple[np.ndarray, np.ndarray, float]:
    """A hook's peg: (its root on the post, unit direction toward the tip, its length)."""
    P = base(o) @ tr(-HOOK_POST, 0, o.size["height"] - 0.05)
    return P[:3, 3], -P[:3, 0], o.size["peg_length"]


PEG_TOP = PEG_HALF
PEG_THREAD_Z = (STOPPER_H - PEG_HALF) / 2


def mug_hole(o: ObjectSpec, xy: tuple[float, float] | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """A mug's handle ring: (the hole's centre, the handle's radial direction, the hole's half height)."""
    s = o.size
    R, H, hl = s["radius"], s["height"], s["handle"]
    th = 0.004
    hh = min(0.025, 0.3 * H)
    B = base(o, xy)
    radial = B[:3, 1]
    hole_x = (0.002 + hl - 2 * th) / 2
    centre = B[:3, 3] + radial * (R - 0.002 + hole_x) + np.array([0, 0, H / 2])
    return centre, radial, hh - th


def knife_frames(o: ObjectSpec) -> tuple[np.ndarray, np.ndarray, float]:
    """(the handle's base frame at its bottom centre, the blade's link frame, the blade length)."""
    L = o.size["length"]
    hl = KNIFE_HANDLE_FRACTION * L
    yaw = math.radians(o.yaw_deg)
    off = L / 2 - hl / 2
    x, y, _ = o.position
    Bh = tr(x - off * math.cos(yaw), y - off * math.sin(yaw), 0.0) @ rz(yaw)
    return Bh, Bh @ tr(hl / 2, 0, 0), L - hl
