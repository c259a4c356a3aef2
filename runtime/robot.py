"""Franka Panda: TCP pose, refined IK, gripper with a finger gear constraint.

Frames: `T_world_ee` is the TCP (panda_grasptarget, link 11) in the world frame;
the gripper's closing axis is the TCP's y axis and its approach axis is +z
(pointing out of the fingers). The home pose points the fingers down.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from bridgeact.runtime._pb import p, pybullet_data

from scipy.spatial.transform import Rotation

from bridgeact.runtime.self_model import SelfModel

ARM_JOINTS = list(range(7))
FINGER_JOINTS = (9, 10)
TCP_LINK = 11
HOME_Q = np.array([0.0, -0.35, 0.0, -2.3, 0.0, 1.95, 0.785])
FINGER_OPEN_M = 0.04  # per finger; full opening 0.08 m
URDF = "franka_panda/panda.urdf"
SELF_JOINTS = (*ARM_JOINTS, *FINGER_JOINTS)  # the joints the self-filter's model copies from the encoders


def pose_matrix(pos, quat_xyzw) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat(quat_xyzw).as_matrix()
    T[:3, 3] = pos
    return T


@dataclass
class IKResult:
    q: np.ndarray
    pos_err_m: float
    rot_err_rad: float
    within_limits: bool

    @property
    def ok(self) -> bool:
        return self.within_limits and self.pos_err_m <= 2e-3 and self.rot_err_rad <= 0.02


class Panda:
    """The arm in the sim client plus a kinematic shadow copy for IK refinement."""

    def __init__(self, cid: int, base_pos=(0.0, 0.0, 0.0), gripper_force_n: float = 40.0) -> None:
        self.cid, self.base_pos = cid, tuple(base_pos)
        self._self_model: SelfModel | None = None  # made on the first frame (self_mask)
        self.body = p.loadURDF(URDF, base_pos, useFixedBase=True,
                               flags=p.URDF_USE_SELF_COLLISION_EXCLUDE_PARENT, physicsClientId=cid)
        # Shadow: a separate DIRECT client, kinematics only, so IK refinement
        # never disturbs the simulated arm.
        self.ik_cid = p.connect(p.DIRECT)
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=self.ik_cid)
        self.shadow = p.loadURDF(URDF, base_pos, useFixedBase=True,
                                 physicsClientId=self.ik_cid)
        info = [p.getJointInfo(self.body, j, physicsClientId=cid) for j in ARM_JOINTS]
        self.q_low = np.array([i[8] for i in info])
        self.q_high = np.array([i[9] for i in info])
        self.q_vmax = np.array([i[11] for i in info])
        self.gripper_force_n = gripper_force_n
        # Gear constraint: the fingers move as one (stops grasp slip / asymmetric closing).
        c = p.createConstraint(self.body, FINGER_JOINTS[0], self.body, FINGER_JOINTS[1], p.JOINT_GEAR,
                               [1, 0, 0], [0, 0, 0], [0, 0, 0], physicsClientId=cid)
        p.changeConstraint(c, gearRatio=-1, erp=0.1, maxForce=50, physicsClientId=cid)
        for j in FINGER_JOINTS:
            p.changeDynamics(self.body, j, lateralFriction=1.5, spinningFriction=0.01, physicsClientId=cid)
        self.reset(HOME_Q)
        self.finger_target = FINGER_OPEN_M

    # --- state -----------------------------------------------------------
    def reset(self, q: np.ndarray) -> None:
        for j, v in zip(ARM_JOINTS, q):
            p.resetJointState(self.body, j, float(v), physicsClientId=self.cid)
        for j in FINGER_JOINTS:
            p.resetJointState(self.body, j, FINGER_OPEN_M, physicsClientId=self.cid)
        self.q_cmd = np.array(q, dtype=float)
        self.command_joints(self.q_cmd)
        self.set_gripper(FINGER_OPEN_M * 2)

    def joints(self) -> np.ndarray:
        return np.array([s[0] for s in p.getJointStates(self.body, ARM_JOINTS, physicsClientId=self.cid)])

    def tcp(self) -> np.ndarray:
        """T_world_ee (4, 4) of the simulated arm."""
        ls = p.getLinkState(self.body, TCP_LINK, computeForwardKinematics=True, physicsClientId=self.cid)
        return pose_matrix(ls[4], ls[5])

    def gripper_width(self) -> float:
        return float(sum(s[0] for s in p.getJointStates(self.body, FINGER_JOINTS, physicsClientId=self.cid)))

    def finger_links(self) -> tuple[int, int]:
        return FINGER_JOINTS

    def self_mask(self, camera, depth: np.ndarray) -> np.ndarray:
        """(H, W) bool: the arm's own pixels in a frame of `depth` from `camera` — its model at its measured
        joints (runtime.self_model), not the simulator's segmentation."""
        if self._self_model is None:
            self._self_model = SelfModel(URDF, self.base_pos, SELF_JOINTS, camera)
        q = np.array([s[0] for s in p.getJointStates(self.body, SELF_JOINTS, physicsClientId=self.cid)])
        return self._self_model.mask(q, depth)

    # --- kinematics ------------------------------------------------------
    def _shadow_fk(self, q: np.ndarray) -> np.ndarray:
        for j, v in zip(ARM_JOINTS, q):
            p.resetJointState(self.shadow, j, float(v), physicsClientId=self.ik_cid)
        ls = p.getLinkState(self.shadow, TCP_LINK, computeForwardKinematics=True, physicsClientId=self.ik_cid)
        return pose_matrix(ls[4], ls[5])

    def ik(self, T_world_ee: np.ndarray, q_seed: np.ndarray | None = None, iters: int = 6,
           tol_m: float = 5e-4) -> IKResult:
        """Damped-least-squares IK (pybullet) refined on the shadow arm to ≤ tol_m."""
        q = np.array(self.q_cmd if q_seed is None else q_seed, dtype=float)
        pos = T_world_ee[:3, 3].tolist()
        quat = Rotation.from_matrix(T_world_ee[:3, :3]).as_quat().tolist()
        ranges = (self.q_high - self.q_low).tolist()
        err, rerr = np.inf, np.inf
        for _ in range(iters):
            for j, v in zip(ARM_JOINTS, q):
                p.resetJointState(self.shadow, j, float(v), physicsClientId=self.ik_cid)
            sol = p.calculateInverseKinematics(
                self.shadow, TCP_LINK, pos, quat, lowerLimits=self.q_low.tolist(),
                upperLimits=self.q_high.tolist(), jointRanges=ranges, restPoses=HOME_Q.tolist(),
                maxNumIterations=60, residualThreshold=1e-5, physicsClientId=self.ik_cid)
            q = np.array(sol[:7])
            T = self._shadow_fk(q)
            err = float(np.linalg.norm(T[:3, 3] - T_world_ee[:3, 3]))
            rerr = float(Rotation.from_matrix(T[:3, :3].T @ T_world_ee[:3, :3]).magnitude())
            if err <= tol_m and rerr <= 5e-3:
                break
        within = bool(np.all(q >= self.q_low - 1e-4) and np.all(q <= self.q_high + 1e-4))
        return IKResult(np.clip(q, self.q_low, self.q_high), err, rerr, within)

    # --- commands --------------------------------------------------------
    def command_joints(self, q: np.ndarray) -> None:
        self.q_cmd = np.asarray(q, dtype=float)
        p.setJointMotorControlArray(self.body, ARM_JOINTS, p.POSITION_CONTROL, targetPositions=self.q_cmd.tolist(),
                                    forces=[87.0] * 4 + [12.0] * 3, positionGains=[0.3] * 7,
                                    physicsClientId=self.cid)

    def set_gripper(self, width_m: float) -> None:
        """Command the total finger opening (0 … 0.08 m) under the bounded grip force."""
        self.finger_target = float(np.clip(width_m / 2, 0.0, FINGER_OPEN_M))
        p.setJointMotorControlArray(self.body, list(FINGER_JOINTS), p.POSITION_CONTROL,
                                    targetPositions=[self.finger_target] * 2,
                                    forces=[self.gripper_force_n] * 2, physicsClientId=self.cid)

    def close(self) -> None:
        if self._self_model is not None:
            self._self_model.close()
        try:
            p.disconnect(self.ik_cid)
        except p.error:
            pass
