"""Grasps to pour with (runtime/scripted/grasp.py's `side` and `rim_pour` styles): which one, and
where the pour will take it.

A side grasp is kept where one of its flips can be reached, its pregrasp move tracked, and its tilt
over the target followed (`side_works`); a mug's handle must lie beyond the fingers. Otherwise the
container is pinched at its rim on the side away from the target (`rim_pour_grasp`). `pour_tilt` is
the grasp carried over the target and tilted as runtime/scripted/pour.py will, for the flip choice.
"""
from __future__ import annotations

import numpy as np

from bridgeact.runtime.scripted.core import (ScriptContext, aabb, base_frame, centre_xy, offset, path_trackable,
                                   reachable, rotate_about, top_down, trackable, translated)
from bridgeact.skills.registry import param

TILT_POINTS = 5  # the tilt is followed at this many poses, upright to full


def handle_dir(sc: ScriptContext, oid: str) -> np.ndarray:
    """A mug's handle direction (xy, unit)."""
    B = base_frame(sc, oid)
    v = (B[:3, :3] @ np.asarray(sc.world.objects[oid].state["handle_dir_local"], float))[:2]
    return v / np.linalg.norm(v)


def side_works(sc: ScriptContext, i: int, oid: str, T: np.ndarray) -> bool:
    """A side grasp T the arm can reach, track the move to (from its pregrasp), and pour from, with a
    mug's handle beyond the fingers (within 60° of the approach)."""
    if sc.world.objects[oid].spec.type == "mug" and float(T[:2, 2] @ handle_dir(sc, oid)) < 0.5:
        return False
    return reachable(sc, T) and trackable(sc, offset(T, 0.10)) and tilt_ok(sc, i, oid, T)


def tilt_ok(sc: ScriptContext, i: int, oid: str, T: np.ndarray) -> bool:
    """The pour's tilt from grasp T can be followed (no pour next: nothing to check)."""
    tilt = pour_tilt(sc, i, oid, T, TILT_POINTS)
    return not tilt or path_trackable(sc, tilt)


def pour_tilt(sc: ScriptContext, i: int, oid: str, T: np.ndarray, n: int = 3) -> list[np.ndarray]:
    """For a grasp the next step pours with: where runtime/scripted/pour.py will take it — over the
    target, tilted about the horizontal axis across the pour direction from upright to full at n poses
    (3: upright, half, full) — so the flip chosen can also get there; [] when no pour follows."""
    nxt = sc.next_use(i, oid)
    if nxt is None or nxt.op != "pour" or nxt.tool != oid:
        return []
    b, tb = sc.world.objects[nxt.target], sc.world.objects[oid]
    c, c_t = centre_xy(sc, oid), centre_xy(sc, nxt.target)
    d = (c_t - c) / np.linalg.norm(c_t - c)
    top = aabb(sc, nxt.target)[1][2]
    lip = np.array([*(c + d * tb.spec.size["radius"]), aabb(sc, oid)[0][2] + tb.height])
    goal = np.array([*(c_t - d * 0.3 * max(b.inner_radius, 0.03)), top + tb.height + 0.012])
    over = translated(T, goal - lip)
    angle = np.radians(float(param(nxt, "angle_deg")))
    return [rotate_about(over, (-d[1], d[0], 0.0), angle * k / (n - 1), goal) for k in range(n)]


def rim_pour_grasp(sc: ScriptContext, i: int, oid: str) -> np.ndarray:
    """Top-down on the rim, the closing axis radial, on the side away from the pour's target (turned up
    to 60° from straight away, to stay clear of a mug's handle)."""
    b = sc.world.objects[oid]
    s = b.spec
    c = base_frame(sc, oid)[:2, 3]
    d = centre_xy(sc, sc.next_use(i, oid).target) - c
    away = -d / np.linalg.norm(d)
    cands = [away]
    if s.type == "mug":
        hd = handle_dir(sc, oid)
        cands = [rot2(away, a) for a in np.radians([0.0, 60.0, -60.0])]
        cands = [min(cands, key=lambda u: float(u @ hd))] if float(away @ hd) > np.cos(np.radians(50)) else [away]
    u = cands[0]
    r = s.size["radius"] - s.size["wall"] / 2
    top = aabb(sc, oid)[1][2]
    return top_down(np.array([c[0] + u[0] * r, c[1] + u[1] * r, top - 0.014]), np.arctan2(u[1], u[0]))


def rot2(v: np.ndarray, a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])
