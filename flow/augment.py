"""Training-view augmentations that change what a clip shows (flow.dataset.TrainView applies them)."""
from __future__ import annotations

import numpy as np


def _rz(deg: float) -> np.ndarray:
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]], np.float32)


def target_points_mask(xyz: np.ndarray, tool0: np.ndarray, target0: np.ndarray, radius: float = 0.02) -> np.ndarray:
    """(Ns,) bool: the scene points (xyz (Ns, 3)) within `radius` of a target query and not of a tool query."""
    if not len(target0):
        return np.zeros(len(xyz), bool)
    d_t = np.linalg.norm(xyz[:, None] - target0[None], axis=2).min(1)
    d_o = np.linalg.norm(xyz[:, None] - tool0[None], axis=2).min(1) if len(tool0) else np.full(len(xyz), np.inf)
    return (d_t < radius) & (d_o >= radius)


def turn_tool(scene: np.ndarray, flow: np.ndarray, roles: np.ndarray, deg: float,
              radius: float = 0.03) -> tuple[np.ndarray, np.ndarray]:
    """A clip whose held tool starts turned by `deg` about the vertical and turns back to the demonstration.

    scene (Ns, 6), flow (Nq, T, 3), roles (Nq,) (0 tool): frame t's tool rows are turned by
    deg · (1 − t / (T − 1)) about the vertical through their centroid at t (frame 0 by deg, the last
    frame as demonstrated); the scene points within `radius` of a first-frame tool row and not of a
    target row (the tool, the hand holding it) are turned by deg about the same axis at frame 0. What a
    demonstrator does from a tool held off-turned: turns it back while carrying on. → (scene, flow), copies.
    """
    scene, flow = scene.copy(), flow.copy()
    tool = roles == 0
    if not tool.any():
        return scene, flow
    tool0, tgt0 = flow[tool, 0].copy(), flow[~tool, 0]
    c0 = tool0.mean(0)
    on = target_points_mask(scene[:, :3], tgt0, tool0, radius)  # roles swapped: by the tool, not by the target
    scene[on, :3] = (scene[on, :3] - c0) @ _rz(deg).T + c0
    T = flow.shape[1]
    for t in range(T):
        c = flow[tool, t].mean(0)
        flow[tool, t] = (flow[tool, t] - c) @ _rz(deg * (1.0 - t / max(T - 1, 1))).T + c
    return scene, flow


def shift_target(scene: np.ndarray, tool0: np.ndarray, flow: np.ndarray, roles: np.ndarray,
                 delta: np.ndarray, radius: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
    """A clip with its target moved by delta (3,) and the tool's motion bent to follow it.

    scene (Ns, 6), tool0 (Nt, 3) the clip's tool queries, flow (Nq, T, 3) with roles (Nq,) (1 target):
    the target rows and the scene points within `radius` of a target query (and not of a tool query)
    move by delta; the tool rows gain delta · t / (T − 1), so the tool reaches the moved target's
    relation to it by the clip's last frame (what a demonstrator heading for the moved target does
    in the last approach). → (scene, flow), copies.
    """
    scene, flow = scene.copy(), flow.copy()
    tgt = flow[roles == 1, 0]
    if len(tgt):
        scene[target_points_mask(scene[:, :3], tool0, tgt, radius), :3] += delta
    flow[roles == 1] += delta
    ramp = np.linspace(0.0, 1.0, flow.shape[1])[:, None] * delta  # (T, 3)
    flow[roles == 0] += ramp
    return scene, flow


def without_target(scene: np.ndarray, tool0: np.ndarray, target0: np.ndarray, radius: float = 0.02) -> np.ndarray:
    """The scene (Ns, 6) with the points by the target removed: what the target-free (guidance) branch sees."""
    return scene[~target_points_mask(scene[:, :3], tool0, target0, radius)]
