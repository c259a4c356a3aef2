"""Synthetic flow samples for quick checks and tests (`--data synthetic:N`): box scenes on a table, four
ops (pick up, push left/right/forward/backward, pull, open a lid), in the sample format of flow/dataset.py."""
from __future__ import annotations

import numpy as np

from bridgeact.flow.base import HORIZON
from bridgeact.flow.dataset import Sample

COLOURS = {"red": (0.85, 0.1, 0.1), "green": (0.1, 0.7, 0.2), "blue": (0.1, 0.2, 0.85), "yellow": (0.9, 0.85, 0.1)}
DIRS = {"left": (0.0, 1.0), "right": (0.0, -1.0), "forward": (1.0, 0.0), "backward": (-1.0, 0.0)}
OPS = ("pickup", "push", "pull", "open")


def _box_points(rng: np.random.Generator, c: np.ndarray, size: np.ndarray, n: int) -> np.ndarray:
    """n points on the top and four sides of an axis-aligned box resting on z = 0."""
    face = rng.integers(0, 5, n)
    u = rng.uniform(-0.5, 0.5, (n, 3)) * size
    p = c + u
    p[:, 2] = rng.uniform(0, size[2], n)
    top = face == 0
    p[top, 2] = size[2]
    for f, (ax, sgn) in enumerate(((0, 1), (0, -1), (1, 1), (1, -1)), start=1):
        sel = face == f
        p[sel, ax] = c[ax] + sgn * size[ax] / 2
    return p


def _scene(rng: np.random.Generator, offset: np.ndarray, c: np.ndarray, size: np.ndarray, colour: str,
           n_scene: int) -> np.ndarray:
    """(n_scene, 6) xyz+rgb: the table, the box and a distractor box of another colour."""
    cnames = list(COLOURS)
    dcol = cnames[(cnames.index(colour) + 1 + int(rng.integers(len(cnames) - 1))) % len(cnames)]
    dsize = rng.uniform([0.05, 0.05, 0.04], [0.12, 0.12, 0.10])
    dc = c + np.array([*(rng.choice([-1, 1], 2) * rng.uniform(0.15, 0.22, 2)), 0.0])
    n_tab = n_scene // 2
    n_box = (n_scene - n_tab) // 2
    tab = np.c_[offset[:2] + rng.uniform(-0.4, 0.4, (n_tab, 2)), np.zeros(n_tab)]
    pts = [tab, _box_points(rng, c, size, n_box), _box_points(rng, dc, dsize, n_scene - n_tab - n_box)]
    rgb = [np.full((n_tab, 3), 0.55), np.tile(COLOURS[colour], (n_box, 1)),
           np.tile(COLOURS[dcol], (n_scene - n_tab - n_box, 1))]
    return np.c_[np.concatenate(pts), np.clip(np.concatenate(rgb) + rng.normal(0, 0.03, (n_scene, 3)), 0, 1)]


def _motion(rng: np.random.Generator, op: str, c: np.ndarray, size: np.ndarray, colour: str, target: np.ndarray,
            n_tool: int, horizon: int) -> tuple[np.ndarray, str]:
    """The op's query motion (Nq, T, 3), gripper rows first, and its text."""
    top_z = size[2]
    grip = lambda centre: centre + rng.normal(0, 0.008, (n_tool, 3))  # noqa: E731
    frac = np.linspace(0.0, 1.0, horizon)
    if op == "open":
        tool = grip(c + np.array([size[0] / 2, 0, top_z + 0.01]))
        hinge = c + np.array([-size[0] / 2, 0, top_z])
        ang = np.deg2rad(rng.uniform(45, 75))
        moving = np.r_[np.ones(n_tool, bool), target[:, 2] >= top_z - 1e-6]
        q0 = np.concatenate([tool, target])
        flow = np.repeat(q0[:, None], horizon, 1)
        for t, f in enumerate(frac):
            a = -ang * f  # rotate about +y at the hinge: front edge goes up
            rot = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
            flow[moving, t] = (q0[moving] - hinge) @ rot.T + hinge
        return flow, f"open the lid of the {colour} box"
    if op == "pickup":
        d = np.array([0, 0, rng.uniform(0.10, 0.15)])
        tool = grip(c + np.array([0, 0, top_z + 0.01]))
        text = f"pick up the {colour} box"
    elif op == "push":
        dname = list(DIRS)[int(rng.integers(len(DIRS)))]
        u = np.array([*DIRS[dname], 0.0])
        d = u * rng.uniform(0.08, 0.15)
        tool = grip(c - u * (size.max() / 2 + 0.02) + np.array([0, 0, top_z / 2]))
        text = f"push the {colour} box {dname}"
    else:
        d = np.array([-rng.uniform(0.08, 0.15), 0, 0])
        tool = grip(c + np.array([0, 0, top_z + 0.01]))
        text = f"pull the {colour} box toward you"
    q0 = np.concatenate([tool, target])
    return q0[:, None] + frac[None, :, None] * d, text


def make_synthetic(n: int, seed: int = 0, n_scene: int = 2048, n_tool: int = 16, n_target: int = 48,
                   horizon: int = HORIZON, n_instances: int = 12) -> list[Sample]:
    """Box scenes; the op (named in the text) moves the tool+target queries.

    pickup: lift 0.10-0.15 m · push {left,right,forward,backward}: slide 0.08-0.15 m ·
    pull: slide toward the camera (-x) 0.08-0.15 m · open: the lid (top-face
    queries) and the gripper rotate 45-75° about the box's back top edge, the
    side queries stay. Positions follow a linear profile plus 2 mm jitter.
    """
    rng = np.random.default_rng(seed)
    inst_rng = np.random.default_rng(12345)
    cnames = list(COLOURS)
    instances = [(cnames[i % len(cnames)], inst_rng.uniform([0.05, 0.05, 0.04], [0.12, 0.12, 0.10]))
                 for i in range(n_instances)]
    out: list[Sample] = []
    for i in range(n):
        iid = int(rng.integers(n_instances))
        colour, size = instances[iid]
        offset = np.array([*rng.uniform(-0.3, 0.3, 2), 0.0])  # world placement of the workspace
        c = offset + np.array([*rng.uniform(-0.1, 0.1, 2), 0.0])
        scene = _scene(rng, offset, c, size, colour, n_scene)
        target = _box_points(rng, c, size, n_target)
        op = OPS[int(rng.integers(len(OPS)))]
        flow, text = _motion(rng, op, c, size, colour, target, n_tool, horizon)
        jitter = rng.normal(0, 0.002, flow.shape)
        jitter[:, 0] = 0
        flow = (flow + jitter).astype(np.float32)
        out.append({"scene": scene.astype(np.float32), "tool": flow[:n_tool, 0].copy(), "target": flow[n_tool:, 0].copy(),
                    "flow": flow, "text": text, "op": op, "episode": f"syn{seed}_{i // 4}",
                    "object_instance": f"box{iid:02d}"})
    return out
