"""The scripted demonstrator's key poses for one step of a generated scene, from the specs alone.

`step_poses(objects, state, step, next_step)` returns the step's alternatives (the grasp as sampled
and turned 180° about its approach axis: the scripted policy takes whichever the arm reaches), each
a list of T_world_ee the arm must reach, or a string saying why the step cannot be done at all (an
object too wide for the fingers). The poses follow runtime/scripted/<op>.py: pregrasp and grasp, the
lift, the door's arc or the drawer's travel to its goal, the place pose over the target, the pour
pose and its tilt, the knife's stroke through the fruit, the ring beyond the peg's tip and on the peg.
`State` carries what earlier steps changed (a door's fraction, where a moved object now stands).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from bridgeact.runtime.generate import geometry as G
from bridgeact.runtime.scripted.clearance import Box, first_clear_yaw
from bridgeact.skills.poses import flip, frame, offset, rotated_about, top_down, translated
from bridgeact.spec import ObjectSpec

MAX_GRASP_WIDTH_M = 0.072  # the fingers open 8 cm; keep 4 mm each side
HOME_YAW = -math.pi / 2
TIP = 0.011  # fingertip beyond the TCP
PULL_TO = 0.45  # an oven door is pulled by its handle this far, then pushed down (runtime/scripted/open.py)
HANDLE_PITCH = math.radians(60.0)
FREE_YAWS = [HOME_YAW + math.radians(a) for a in (0.0, 45.0, -45.0, 90.0)]  # runtime/scripted/core.free_yaws
POUR_ANGLE = math.radians(110.0)


@dataclass
class State:
    xy: dict[str, tuple[float, float]] = field(default_factory=dict)  # where each object stands now
    joint: dict[str, float] = field(default_factory=dict)  # furniture joint fractions now
    held: str | None = None


def _xy(o: ObjectSpec, st: State) -> np.ndarray:
    return np.asarray(st.xy.get(o.id, o.position[:2]), float)


def _near_yaw(yaws: list[float], ref: float) -> float:
    def d(a: float) -> float:
        x = (a - ref) % math.pi
        return min(x, math.pi - x)
    return min(yaws, key=d)


def _rot2(v: np.ndarray, a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def grasp_style(o: ObjectSpec, next_step: dict | None) -> str:
    """runtime/scripted/grasp.style_for on specs: handle, knife, side or rim_pour (pour), rim, neck, top."""
    if o.type in ("oven", "cabinet", "drawer"):
        return "handle"
    if o.type == "knife":
        return "knife"
    pours = next_step is not None and next_step.get("op") == "pour" and next_step.get("tool") == o.id
    if pours:
        return "rim_pour" if o.type in ("cup", "mug", "bowl") and 2 * o.size["radius"] > MAX_GRASP_WIDTH_M else "side"
    if o.type in ("mug", "bowl", "basket"):
        return "rim"
    return "neck" if o.type == "bottle" else "top"


def handle_grasp(o: ObjectSpec, f: float) -> np.ndarray:
    H = G.handle_frame(o, f)
    inward = H[:3, 0]
    if o.type in ("oven", "drawer"):
        return frame(H[:3, 3] + H[:3, 2] * 0.004, -H[:3, 2], inward)
    T = frame(H[:3, 3], inward, H[:3, 1])
    side = np.cross([0.0, 0.0, 1.0], inward)
    if np.linalg.norm(side) > 0.3:
        T = rotated_about(T, side, HANDLE_PITCH, H[:3, 3])
    return T


def grasp_pose(o: ObjectSpec, st: State, style: str, toward: np.ndarray | None,
               boxes: Sequence[Box] = ()) -> np.ndarray | str:
    """The grasp (T_world_ee) of runtime/scripted/grasp.grasp_pose, or why there is none; `boxes`, the
    other objects (clearance.py), decide a free yaw as the demonstrator does."""
    c = _xy(o, st)
    h = G.height(o)
    yaw = math.radians(o.yaw_deg)
    if style == "handle":
        return handle_grasp(o, st.joint.get(o.id, (o.joint or {}).get("start", 0.0)))
    if style == "knife":
        Bh, _, _ = G.knife_frames(o)
        return top_down(Bh[:3, 3] + Bh[:3, 2] * 0.55 * o.size["blade_height"], yaw + math.pi / 2)
    if style in ("side", "rim_pour") and toward is not None:
        d = (toward - c) / max(np.linalg.norm(toward - c), 1e-6)
        if style == "side":
            if 2 * o.size["radius"] > MAX_GRASP_WIDTH_M:
                return f"the {o.type} is {2 * o.size['radius'] * 100:.1f} cm wide, more than the fingers take"
            a = np.array([-d[1], d[0]])
            z = a if a @ c > 0 else -a
            if o.type == "mug":  # from the side away from the handle, which must lie beyond the fingers
                hd = np.array([-math.sin(yaw), math.cos(yaw)])
                z = a if a @ hd > 0 else -a
                if float(z @ hd) < 0.5:
                    return "the mug's handle is beside the fingers of a side grasp"
            return frame(np.array([*c, 0.55 * h]), (*z, 0.0), (*d, 0.0))
        u = -d  # rim_pour: pinch the wall on the far side from the target, clear of a mug's handle
        if o.type == "mug":
            hd = np.array([-math.sin(yaw), math.cos(yaw)])
            if float(u @ hd) > math.cos(math.radians(50)):
                u = min((_rot2(u, math.radians(a)) for a in (0.0, 60.0, -60.0)), key=lambda w: float(w @ hd))
        r = o.size["radius"] - o.size["wall"] / 2
        return top_down(np.array([*(c + u * r), h - 0.014]), math.atan2(u[1], u[0]))
    if style == "neck":
        return top_down(np.array([*c, h - 0.015]), HOME_YAW)
    if style == "rim":
        s = o.size
        if o.type == "mug":
            hd = np.array([-math.sin(yaw), math.cos(yaw)])  # the handle points along local +y
            u, r = -hd, s["radius"] - s["wall"] / 2
        elif o.type == "basket":
            toward_robot = -c / np.linalg.norm(c)
            axes = [np.array([math.cos(yaw), math.sin(yaw)]), np.array([-math.sin(yaw), math.cos(yaw)])]
            axes = [axes[0], -axes[0], axes[1], -axes[1]]
            k = int(np.argmax([a @ toward_robot for a in axes]))
            u, r = axes[k], (s["x"] if k < 2 else s["y"]) / 2 - s["wall"] / 2
        else:
            u, r = -c / np.linalg.norm(c), s["radius"] - s["wall"] / 2
        return top_down(np.array([*(c + u * r), h - 0.014]), math.atan2(u[1], u[0]))
    if G.top_width(o) > MAX_GRASP_WIDTH_M:
        return f"the {o.type} is {G.top_width(o) * 100:.1f} cm wide, more than the fingers take"
    if o.type == "block":
        psi = _near_yaw([yaw, yaw + math.pi / 2], HOME_YAW)
        yaws, z = [psi, psi + math.pi / 2], max(0.5 * h, min(h - 0.02, 0.03))
    elif o.type == "fruit" and o.shape == "banana":
        yaws, z = [yaw + math.pi / 2], 0.5 * h
    elif o.type == "fruit":
        yaws, z = FREE_YAWS, 0.5 * h
    else:
        yaws, z = FREE_YAWS, max(0.5 * h, h - 0.025)
    pos = np.array([*c, z])
    return top_down(pos, first_clear_yaw(pos, yaws, boxes, 0.08))


def approach(T: np.ndarray) -> list[np.ndarray]:
    """Pregrasp (10 cm back along the approach) and the grasp."""
    return [offset(T, 0.10), T]


def interp(T0: np.ndarray, T1: np.ndarray, n: int) -> list[np.ndarray]:
    """n poses from T0 to T1 (both included): position lerp, rotation slerp — the controller's straight move."""
    from scipy.spatial.transform import Rotation, Slerp

    sl = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([T0[:3, :3], T1[:3, :3]])))
    out = []
    for a in np.linspace(0.0, 1.0, n):
        T = np.eye(4)
        T[:3, :3] = sl([a]).as_matrix()[0]
        T[:3, 3] = (1 - a) * T0[:3, 3] + a * T1[:3, 3]
        out.append(T)
    return out


def with_flips(build) -> list[list[np.ndarray]]:
    """The step's poses built on the grasp as sampled and turned 180° about its approach axis."""
    return [build(False), build(True)]


def arc(o: ObjectSpec, T0: np.ndarray, f0: float, f1: float, n: int = 2) -> list[np.ndarray]:
    """The held handle's TCP along the joint from fraction f0 to f1 (n points, the end included)."""
    lo, hi = G.joint_range(o)
    dq = (f1 - f0) * (hi - lo)
    p, axis = G.hinge(o)
    if o.type == "drawer":
        return [translated(T0, axis * dq * k / n) for k in range(1, n + 1)]
    return [rotated_about(T0, axis, dq * k / n, p) for k in range(1, n + 1)]
