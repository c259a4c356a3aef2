"""What the affordance policy may use of the world: a real robot's interface.

`RobotInterface` exposes camera frames, the arm's own joints/TCP/gripper and motion commands — nothing
about object poses or labels. Its observations carry rgb, depth, the camera's calibration and the
robot's self-mask (its own model rendered at its measured joints, runtime/self_model.py, not the
segmentation buffer); `seg` and `labels` are None. The simulator's segmentation of each frame it hands out goes to a `Segmentation` channel
instead, which only a privileged grounder (`oracle`) is given. Skills talk to the world only through
this facade, so they never import pybullet.
"""
from __future__ import annotations

import weakref
from typing import Any

import numpy as np

from bridgeact.grounding.base import GroundingError, Observation
from bridgeact.runtime.control import Unreachable
from bridgeact.runtime.world import World

__all__ = ["RobotInterface", "Segmentation", "Unreachable"]


class Segmentation:
    """The simulator's segmentation of the frames a `RobotInterface` handed out (privileged): called with
    one of those observations → (seg (H, W) int32, labels {seg value: "<id>" or "<id>/<part>"}). The
    executor gives it to the `oracle` grounder only; a frame no longer referenced is forgotten."""

    def __init__(self) -> None:
        self._frames: list[tuple[weakref.ref, np.ndarray, dict[int, str]]] = []

    def keep(self, obs: Observation, seg: np.ndarray, labels: dict[int, str]) -> None:
        self._frames = [f for f in self._frames if f[0]() is not None]
        self._frames.append((weakref.ref(obs), seg, labels))

    def __call__(self, obs: Observation) -> tuple[np.ndarray, dict[int, str]]:
        frame: Observation | None = obs
        while frame is not None:  # a frame cut from one it handed out (`derived_from`) has its segmentation
            for ref, seg, labels in reversed(self._frames):
                if ref() is frame:
                    return seg, labels
            frame = frame.derived_from
        raise GroundingError("no simulator segmentation for this frame (not one the robot interface took)")


class RobotInterface:
    def __init__(self, world: World, faults: Any = None, segmentation: Segmentation | None = None) -> None:
        self._w = world
        self.faults = faults  # runtime.faults.FaultInjector or None: corrupts frames like a real camera might
        self._segmentation = segmentation  # where each frame's segmentation goes (the oracle's channel)
        self.last_obs: Observation | None = None

    # --- sensing -----------------------------------------------------------
    @property
    def sim_time(self) -> float:
        return self._w.sim_time

    def observe(self) -> Observation:
        """The camera's frame (after the scenario's camera faults): rgb, depth, K, T_world_cam and the
        robot's self-mask; no segmentation or labels."""
        frame = self._w.observe()  # the simulated camera, with its segmentation buffer (the world's side)
        if self.faults is not None:
            frame = self.faults.filter(frame)
        obs = Observation(rgb=frame.rgb, depth=frame.depth, K=frame.K, T_world_cam=frame.T_world_cam,
                          sim_time_s=frame.sim_time_s, self_mask=frame.self_mask)
        if self._segmentation is not None:
            self._segmentation.keep(obs, frame.seg, frame.labels)
        self.last_obs = obs
        return obs

    def tcp(self) -> np.ndarray:
        """T_world_ee (4, 4), from the arm's own joint encoders."""
        return self._w.robot.tcp()

    def joints(self) -> np.ndarray:
        return self._w.robot.joints()

    def gripper_width(self) -> float:
        return self._w.robot.gripper_width()

    def gripper_points(self, n: int = 32) -> np.ndarray:
        """(n, 3) world points on the two finger pads — the tool queries of single-object ops."""
        T = self.tcp()
        half = max(self.gripper_width() / 2, 0.004)
        rng = np.random.default_rng(0)
        local = np.stack([rng.uniform(-0.008, 0.008, n), np.where(np.arange(n) % 2 == 0, half, -half),
                          rng.uniform(-0.02, 0.0, n)], axis=1)  # pads: ±y, just behind the tip (−z)
        return (local @ T[:3, :3].T + T[:3, 3]).astype(np.float32)

    # --- acting --------------------------------------------------------------
    def move_to(self, T_world_ee: np.ndarray, speed: float = 1.0, check: bool = True) -> None:
        """Start a smooth move; raises Unreachable (with the reason) before moving unless `check`
        is off (a via point on a held door's arc: the controller tracks it as well as it can)."""
        self._w.controller.set_speed(speed)
        self._w.controller.set_target(T_world_ee, check=check)

    def reachable(self, T_world_ee: np.ndarray) -> bool:
        try:
            self._w.controller.check_reachable(T_world_ee)
            return True
        except Unreachable:
            return False

    def reachable_chain(self, Ts: list[np.ndarray]) -> bool:
        """Whether the arm can pass through the T_world_ee poses in turn from its commanded joints
        (IK seeded with the previous pose's solution, within joint limits, as the controller tracks)."""
        q = None
        for T in Ts:
            res = self._w.robot.ik(T, q_seed=q, iters=8)
            if not (res.within_limits and res.pos_err_m <= 5e-3 and res.rot_err_rad <= 0.05):
                return False
            q = res.q
        return True

    def motion_done(self, tol_m: float = 0.004) -> bool:
        return self._w.controller.done and self._w.controller.tracking_error_m() < tol_m

    def commanded_tcp(self) -> np.ndarray:
        return self._w.controller.commanded()

    def hold(self) -> None:
        self._w.controller.hold()

    def set_gripper(self, width_m: float) -> None:
        self._w.robot.set_gripper(width_m)
