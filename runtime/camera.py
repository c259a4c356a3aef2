"""RGB-D + segmentation camera (pybullet renderer) with OpenCV-convention pose.

`capture` returns the simulator's whole frame — rgb, depth and the segmentation buffer with its labels
(privileged); the robot's self-mask is its own model's (runtime/self_model.py), added by `World.observe`.

`T_world_cam`: x right, y down, z forward (optical axis). Depth is metric, along
the optical axis. The EGL hardware renderer is used when its plugin loaded,
TinyRenderer otherwise.
"""
from __future__ import annotations

import math
import pkgutil

import numpy as np
from bridgeact.runtime._pb import p, quiet

from bridgeact.grounding.base import Observation
from bridgeact.spec import CameraSpec, LightSpec


def load_egl(cid: int) -> bool:
    """Load the EGL renderer plugin into client `cid`; False when it is missing or fails (TinyRenderer then)."""
    egl = pkgutil.get_loader("eglRenderer")
    if egl is None:
        return False
    try:
        with quiet():
            return p.loadPlugin(egl.get_filename(), "_eglRendererPlugin", physicsClientId=cid) >= 0
    except Exception:  # noqa: BLE001 - plugin load failures fall back to TinyRenderer
        return False


def focal_px(spec: CameraSpec) -> float:
    """The pinhole focal length (px) of `spec`'s image: its vertical field of view over its height."""
    return (spec.height / 2) / math.tan(math.radians(spec.fov_deg) / 2)


def look_at_pose(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    eye, target, up = (np.asarray(v, dtype=float) for v in (eye, target, up))
    f = target - eye
    f /= np.linalg.norm(f)
    r = np.cross(f, up)
    if np.linalg.norm(r) < 1e-6:  # looking straight down: pick +y as "up" in the image
        r = np.cross(f, [0.0, 1.0, 0.0])
    r /= np.linalg.norm(r)
    d = np.cross(f, r)
    T = np.eye(4)
    T[:3, :3] = np.stack([r, d, f], axis=1)
    T[:3, 3] = eye
    return T


class Camera:
    def __init__(self, spec: CameraSpec, cid: int, use_egl: bool, rng: np.random.Generator,
                 light: LightSpec | None = None) -> None:
        self.spec, self.cid, self.rng = spec, cid, rng
        # the scene's light (scenario `scene.light`) as getCameraImage arguments; none: the renderer's default
        self.light_args = {} if light is None else {
            "lightDirection": list(light.direction), "lightAmbientCoeff": light.ambient,
            "lightDiffuseCoeff": light.diffuse}
        self.renderer = p.ER_BULLET_HARDWARE_OPENGL if use_egl else p.ER_TINY_RENDERER
        self.set_pose(spec.position, spec.look_at)
        W, H = spec.width, spec.height
        self.proj = p.computeProjectionMatrixFOV(spec.fov_deg, W / H, spec.near, spec.far)
        fy = focal_px(spec)
        self.K = np.array([[fy, 0, W / 2], [0, fy, H / 2], [0, 0, 1.0]])

    def set_pose(self, eye, target) -> None:
        self.eye, self.target = np.asarray(eye, float), np.asarray(target, float)
        self.T_world_cam = look_at_pose(eye, target)
        up = -self.T_world_cam[:3, 1]  # image up
        self.view = p.computeViewMatrix(list(eye), list(target), up.tolist())

    def capture(self, sim_time_s: float, labels: dict[int, str]) -> Observation:
        s = self.spec
        with quiet():  # the EGL renderer prints its GL vendor on first use
            _, _, rgba, zbuf, seg = p.getCameraImage(
                s.width, s.height, self.view, self.proj, renderer=self.renderer,
                flags=p.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX, physicsClientId=self.cid, **self.light_args)
        rgba = np.reshape(np.asarray(rgba, dtype=np.uint8), (s.height, s.width, 4))
        zbuf = np.reshape(np.asarray(zbuf, dtype=np.float32), (s.height, s.width))
        seg = np.reshape(np.asarray(seg, dtype=np.int64), (s.height, s.width))
        depth = (s.far * s.near / (s.far - (s.far - s.near) * zbuf)).astype(np.float32)
        depth[zbuf >= 1.0] = 0.0  # background: no return
        if s.depth_noise_m > 0:
            depth = depth + self.rng.normal(0.0, s.depth_noise_m, depth.shape).astype(np.float32)
        return Observation(rgb=rgba[..., :3].copy(), depth=depth, K=self.K.copy(),
                           T_world_cam=self.T_world_cam.copy(), sim_time_s=sim_time_s,
                           seg=seg.astype(np.int32), labels=dict(labels))
