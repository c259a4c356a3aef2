"""The view check: does the scene's camera see every object its task names?

A generated scene is only a fair task for a camera-only policy when the objects its steps and success
predicates name are in the camera's view. `out_of_view(scn, ids)` projects points spread over each named
object's upright box (runtime/generate/geometry.py `box`, the scenario's camera with runtime/camera.py's
pinhole model) into the image and names the first object of which too little lands inside it.
Occlusion by other objects or the arm is not checked (the layout keeps the task objects apart).
"""
from __future__ import annotations

from typing import Any, Iterable

import numpy as np

from bridgeact.runtime.camera import focal_px, look_at_pose
from bridgeact.runtime.generate import geometry as G
from bridgeact.spec import ObjectSpec

MIN_INSIDE = 0.9  # share of an object's box points that must project inside the image
MARGIN_PX = 6  # ... at least this far from the image border
GRID = np.linspace(0.0, 1.0, 4)


def box_points(o: ObjectSpec) -> np.ndarray:
    """(64, 3) points on a 4×4×4 grid over the object's upright box, world frame."""
    cx, cy, hx, hy, top = G.box(o)
    z0 = float(o.position[2]) if o.type in G.FURNITURE_TYPES else 0.0
    g = np.stack(np.meshgrid(GRID, GRID, GRID, indexing="ij"), -1).reshape(-1, 3)
    lo = np.array([cx - hx, cy - hy, min(z0, top)])
    hi = np.array([cx + hx, cy + hy, max(z0 + 0.01, top)])
    return lo + g * (hi - lo)


def project(camera: Any, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World points `pts` (N, 3) → pixel columns u, rows v and depths z (N,) in `camera`'s image (a
    CameraSpec), runtime/camera.py's pinhole model and pose."""
    T = look_at_pose(camera.position, camera.look_at)  # T_world_cam: x right, y down, z forward
    p_cam = (pts - T[:3, 3]) @ T[:3, :3]  # (N, 3) camera frame
    f, z = focal_px(camera), p_cam[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        return f * p_cam[:, 0] / z + camera.width / 2, f * p_cam[:, 1] / z + camera.height / 2, z


def inside_share(camera: Any, pts: np.ndarray) -> float:
    """Share of the world points `pts` (N, 3) that project inside `camera`'s image (a CameraSpec)."""
    u, v, z = project(camera, pts)
    W, H = camera.width, camera.height
    ok = (z > camera.near) & (u >= MARGIN_PX) & (u <= W - MARGIN_PX) & (v >= MARGIN_PX) & (v <= H - MARGIN_PX)
    return float(ok.mean())


def task_ids(steps: Iterable[dict], success: Iterable[dict]) -> list[str]:
    """The object ids the task's steps (target, tool) and success predicates (what, target) name, in order."""
    out: list[str] = []
    for d in [*steps, *success]:
        for key in ("target", "tool", "what", "on", "in"):
            v = d.get(key)
            if isinstance(v, str) and v not in out:
                out.append(v)
    return out


def out_of_view(scn: Any, ids: Iterable[str]) -> str | None:
    """Why the camera cannot see the task (the first object mostly outside the image), or None."""
    objs = {o.id: o for o in scn.objects}
    for oid in ids:
        o = objs.get(oid)
        if o is None:
            continue
        share = inside_share(scn.camera, box_points(o))
        if share < MIN_INSIDE:
            return f"`{oid}` is {100 * (1 - share):.0f} % outside the camera's image"
    return None
