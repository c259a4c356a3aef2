"""Ruckig streaming controller on the TCP pose.

Ruckig (community edition) smooths point-to-point targets under velocity,
acceleration and jerk limits; we stream a new target whenever the skill layer
has one. The 6 DoF state is the TCP position (3) and a rotation vector (3)
around a reference orientation `R_ref` that is re-anchored at the current
commanded orientation each time a target is set (so the rotation vector stays
small and well-defined). Every physics step: Ruckig update → T_world_ee_cmd →
refined IK → joint position control.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from ruckig import InputParameter, OutputParameter, Result, Ruckig, RuckigError
from scipy.spatial.transform import Rotation

from bridgeact.runtime.robot import Panda


def _flush(xs, tol: float = 1e-12) -> list[float]:
    """Round-off (|x| < tol) set to zero: Ruckig fails on a target it holds with 1e-17 velocities."""
    return [0.0 if abs(float(x)) < tol else float(x) for x in xs]


@dataclass
class Limits:
    v_lin: float = 0.35  # m/s
    a_lin: float = 1.5  # m/s^2
    j_lin: float = 12.0  # m/s^3
    v_ang: float = 1.5  # rad/s
    a_ang: float = 5.0
    j_ang: float = 30.0

    def __post_init__(self) -> None:
        for k, v in self.__dict__.items():
            if not (v > 0 and np.isfinite(v)):
                raise ValueError(f"`{k}` must be a positive finite number, got {v!r}")


class Unreachable(RuntimeError):
    pass


class PoseController:
    """Streams TCP pose targets through Ruckig to the Panda's joints."""

    def __init__(self, robot: Panda, dt: float, limits: Limits | None = None) -> None:
        self.robot, self.dt = robot, dt
        self.limits = limits or Limits()
        self.otg = Ruckig(6, dt)
        self.inp, self.out = InputParameter(6), OutputParameter(6)
        T = robot.tcp()
        self.R_ref = T[:3, :3].copy()
        self.inp.current_position = [*T[:3, 3], 0.0, 0.0, 0.0]
        self.inp.current_velocity = [0.0] * 6
        self.inp.current_acceleration = [0.0] * 6
        self.inp.target_position = list(self.inp.current_position)
        self.inp.target_velocity = [0.0] * 6
        self.set_speed(1.0)
        self.T_target = T.copy()
        self.active = False
        self.last_ik_err_m = 0.0

    def set_speed(self, scale: float) -> None:
        """Scale the velocity limits (0 < scale ≤ 1); acceleration/jerk stay."""
        L, s = self.limits, float(np.clip(scale, 0.05, 1.0))
        self.inp.max_velocity = [L.v_lin * s] * 3 + [L.v_ang * s] * 3
        self.inp.max_acceleration = [L.a_lin] * 3 + [L.a_ang] * 3
        self.inp.max_jerk = [L.j_lin] * 3 + [L.j_ang] * 3

    # --- commanded state -------------------------------------------------
    def commanded(self) -> np.ndarray:
        """T_world_ee_cmd (4, 4): where Ruckig has the TCP now."""
        c = np.asarray(self.inp.current_position)
        T = np.eye(4)
        T[:3, :3] = self.R_ref @ Rotation.from_rotvec(c[3:]).as_matrix()
        T[:3, 3] = c[:3]
        return T

    def check_reachable(self, T_target: np.ndarray) -> None:
        res = self.robot.ik(T_target, iters=8)
        if not res.within_limits:
            raise Unreachable("target needs joints beyond their limits")
        if res.pos_err_m > 5e-3 or res.rot_err_rad > 0.05:
            raise Unreachable(f"target is out of reach (IK error {res.pos_err_m * 1000:.0f} mm, "
                              f"{np.degrees(res.rot_err_rad):.0f}°) at {np.round(T_target[:3, 3], 3).tolist()}")

    def set_target(self, T_target: np.ndarray, check: bool = True) -> None:
        """Start moving toward T_world_ee_target; raises Unreachable before moving."""
        if check:
            self.check_reachable(T_target)
        # Re-anchor the rotation coordinates at the current commanded orientation.
        c = np.asarray(self.inp.current_position)
        R_delta = Rotation.from_rotvec(c[3:]).as_matrix()
        v = np.asarray(self.inp.current_velocity)
        a = np.asarray(self.inp.current_acceleration)
        self.R_ref = self.R_ref @ R_delta
        self.inp.current_position = [*c[:3], 0.0, 0.0, 0.0]
        self.inp.current_velocity = _flush([*v[:3], *(R_delta.T @ v[3:])])
        self.inp.current_acceleration = _flush([*a[:3], *(R_delta.T @ a[3:])])
        r = Rotation.from_matrix(self.R_ref.T @ T_target[:3, :3]).as_rotvec()
        self.inp.target_position = [*T_target[:3, 3], *r]
        self.inp.target_velocity = [0.0] * 6
        self.T_target = T_target.copy()
        self.active = True

    def hold(self) -> None:
        """Stop at the current commanded pose (smoothly)."""
        self.set_target(self.commanded(), check=False)

    def reset_to_robot(self) -> None:
        T = self.robot.tcp()
        self.R_ref = T[:3, :3].copy()
        self.inp.current_position = [*T[:3, 3], 0.0, 0.0, 0.0]
        self.inp.current_velocity = [0.0] * 6
        self.inp.current_acceleration = [0.0] * 6
        self.inp.target_position = list(self.inp.current_position)
        self.active = False

    # --- per physics step -------------------------------------------------
    def step(self) -> None:
        if self.active:
            try:
                res = self.otg.update(self.inp, self.out)
            except RuckigError:
                # numerically degenerate input (round-off velocities of 1e-17 at a target it already
                # holds): Ruckig's synchronisation fails on it; flush round-off and try once more
                self.inp.current_velocity = _flush(self.inp.current_velocity, 1e-6)
                self.inp.current_acceleration = _flush(self.inp.current_acceleration, 1e-6)
                res = self.otg.update(self.inp, self.out)
            if res not in (Result.Working, Result.Finished):
                raise RuntimeError(f"ruckig failed: {res}")
            self.out.pass_to_input(self.inp)
            if res == Result.Finished:
                self.active = False
        ik = self.robot.ik(self.commanded(), iters=3)
        self.last_ik_err_m = ik.pos_err_m
        self.robot.command_joints(ik.q)

    @property
    def done(self) -> bool:
        return not self.active

    def tracking_error_m(self) -> float:
        return float(np.linalg.norm(self.robot.tcp()[:3, 3] - self.commanded()[:3, 3]))
