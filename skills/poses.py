"""Pose helpers shared by the affordance skills and the scripted policy (pure numpy, T_world_ee (4, 4))."""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

Z_UP = np.array([0.0, 0.0, 1.0])


def frame(pos, z_axis, y_axis) -> np.ndarray:
    """T_world_ee from the approach (z) and closing (y) axes; y is orthogonalised against z."""
    z = np.asarray(z_axis, float)
    z = z / np.linalg.norm(z)
    y = np.asarray(y_axis, float)
    y = y - (y @ z) * z
    y /= np.linalg.norm(y)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = np.cross(y, z), y, z, pos
    return T


def flip(T: np.ndarray) -> np.ndarray:
    """The same grasp turned 180° about the approach axis (a parallel gripper is symmetric)."""
    return T @ np.diag([-1.0, -1.0, 1.0, 1.0])


def rotated_about(T: np.ndarray, axis, angle: float, point) -> np.ndarray:
    """T_world_ee after a world rotation of `angle` (rad) about `axis` through `point`."""
    axis, point = np.asarray(axis, float), np.asarray(point, float)
    R = Rotation.from_rotvec(axis / np.linalg.norm(axis) * angle).as_matrix()
    out = np.eye(4)
    out[:3, :3] = R @ T[:3, :3]
    out[:3, 3] = R @ (T[:3, 3] - point) + point
    return out


def interpolate(T0: np.ndarray, T1: np.ndarray, n: int) -> list[np.ndarray]:
    """n T_world_ee poses from T0 (excluded) to T1 (included): linear position, slerped rotation."""
    slerp = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([T0[:3, :3], T1[:3, :3]])))
    out = []
    for u in np.linspace(0.0, 1.0, n + 1)[1:]:
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = slerp(u).as_matrix(), (1 - u) * T0[:3, 3] + u * T1[:3, 3]
        out.append(T)
    return out


def top_down(pos, closing_yaw: float) -> np.ndarray:
    """A top-down grasp frame at `pos`: approach (z) straight down, fingers closing along `closing_yaw`."""
    return frame(pos, (0, 0, -1), (np.cos(closing_yaw), np.sin(closing_yaw), 0))


def offset(T: np.ndarray, back: float) -> np.ndarray:
    """T moved `back` metres against its approach axis."""
    out = T.copy()
    out[:3, 3] = T[:3, 3] - back * T[:3, 2]
    return out


def translated(T: np.ndarray, d) -> np.ndarray:
    """T moved by the world vector `d` (metres), its rotation kept."""
    out = T.copy()
    out[:3, 3] = T[:3, 3] + np.asarray(d, float)
    return out
