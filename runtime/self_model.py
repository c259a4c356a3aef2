"""The robot's self-filter: which camera pixels show the robot's own body, from its own model.

A copy of the arm (its URDF, on its own mount) lives in a pybullet client that holds nothing else. Set to
the arm's measured joints (the seven arm joints and the two fingers, from its encoders) it is rendered
through the calibrated camera; a pixel is the robot's where the model covers it and the frame measured
nothing clearly in front of the model (within `margin_m` plus four depth-noise sigmas) — the ROS
robot_self_filter's rule. It reads no segmentation buffer and nothing of the world but the robot's own
joints, so a real robot could compute the same mask.

Shapes: depth (H, W) float32 metres along the camera z axis (0: no return); mask (H, W) bool.
"""
from __future__ import annotations

import numpy as np

from bridgeact.runtime._pb import p, pybullet_data, quiet
from bridgeact.runtime.camera import load_egl


class SelfModel:
    """The robot's model in a client of its own: `mask(joints, depth)` → its pixels in a frame."""

    def __init__(self, urdf: str, base_pos: tuple[float, float, float], joint_ids: tuple[int, ...],
                 camera, margin_m: float = 0.0) -> None:
        if margin_m < 0:
            raise ValueError(f"`margin_m` must be ≥ 0, got {margin_m}")
        self.camera, self.joint_ids = camera, tuple(joint_ids)
        self.tol_m = margin_m + 4.0 * camera.spec.depth_noise_m
        self.cid = p.connect(p.DIRECT)
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=self.cid)
        if camera.renderer == p.ER_BULLET_HARDWARE_OPENGL:
            load_egl(self.cid)
        self.body = p.loadURDF(urdf, base_pos, useFixedBase=True, physicsClientId=self.cid)

    def mask(self, joints: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """(H, W) bool: the robot's pixels in a frame of measured `depth` taken at `joints` (one value per
        `joint_ids` entry, as the encoders read them)."""
        for j, v in zip(self.joint_ids, joints):
            p.resetJointState(self.body, j, float(v), physicsClientId=self.cid)
        cam, s = self.camera, self.camera.spec
        with quiet():
            _, _, _, zbuf, _ = p.getCameraImage(s.width, s.height, cam.view, cam.proj, renderer=cam.renderer,
                                                flags=p.ER_NO_SEGMENTATION_MASK, physicsClientId=self.cid)
        zbuf = np.reshape(np.asarray(zbuf, dtype=np.float32), (s.height, s.width))
        model = (s.far * s.near / (s.far - (s.far - s.near) * zbuf)).astype(np.float32)  # (H, W) metres
        covered = model < 0.999 * s.far  # the far plane (the renderer's background) is not the robot
        in_front = np.isfinite(depth) & (depth > 0) & (depth < model - self.tol_m)
        return covered & ~in_front

    def close(self) -> None:
        try:
            with quiet():
                p.disconnect(self.cid)
        except p.error:
            pass
