"""Floating two-finger hand: the embodiment of the "human" demonstrations.

A free body (palm) whose base frame IS the TCP (z = approach, y = closing
axis, like the Franka's panda_grasptarget), driven by a fixed constraint to
the commanded pose, with two prismatic fingers geared together under a
bounded grip force. It has the interface `PoseController` needs from a robot
(`tcp`, `ik`, `command_joints`), so the same Ruckig controller and the same
op scripts drive it; "IK" is the identity (the command is the pose itself).

`install_hand(world)` swaps the Franka out of a built World for this hand.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from bridgeact.runtime._pb import p
from bridgeact.runtime.robot import IKResult, pose_matrix
from bridgeact.runtime.shapes import Link, Shape, multibody

FINGER_OPEN_M = 0.04  # per finger; full opening 0.08 m like the Franka
SKIN = (0.93, 0.76, 0.65, 1.0)


class FloatingHand:
    label = "hand"

    def __init__(self, cid: int, T0: np.ndarray, grip_force_n: float = 40.0, max_force_n: float = 400.0) -> None:
        self.cid = cid
        self.gripper_force_n = grip_force_n
        palm = [Shape("box", (0.022, 0.07, 0.02), (0, 0, -0.057)),  # palm: 3.7–7.7 cm behind the TCP
                Shape("box", (0.012, 0.02, 0.03), (0, 0, -0.1))]  # wrist stub
        fingers = []
        for sgn in (1.0, -1.0):
            fingers.append(Link("finger", [Shape("box", (0.011, 0.007, 0.024), (0, sgn * 0.007, -0.013))],
                                0.03, -1, p.JOINT_PRISMATIC, (0, sgn, 0), (0, 0, 0), limits=(0.0, FINGER_OPEN_M)))
        quat = Rotation.from_matrix(T0[:3, :3]).as_quat()
        self.body = multibody(palm, 0.6, fingers, T0[:3, 3], quat, SKIN, cid)
        for j in (0, 1):
            p.changeDynamics(self.body, j, lateralFriction=1.5, spinningFriction=0.01, physicsClientId=cid)
        p.changeDynamics(self.body, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=cid)
        self.cons = p.createConstraint(self.body, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0],
                                       list(T0[:3, 3]), childFrameOrientation=list(quat), physicsClientId=cid)
        p.changeConstraint(self.cons, maxForce=max_force_n, physicsClientId=cid)
        gear = p.createConstraint(self.body, 0, self.body, 1, p.JOINT_GEAR, [0, 1, 0], [0, 0, 0], [0, 0, 0],
                                  physicsClientId=cid)
        p.changeConstraint(gear, gearRatio=-1, erp=0.1, maxForce=50, physicsClientId=cid)
        for j in (0, 1):
            p.resetJointState(self.body, j, FINGER_OPEN_M, physicsClientId=cid)
        self.q_cmd = self._pose7(T0)
        self.set_gripper(2 * FINGER_OPEN_M)

    # --- the robot interface PoseController and RobotInterface use ---------------------
    @staticmethod
    def _pose7(T: np.ndarray) -> np.ndarray:
        return np.r_[T[:3, 3], Rotation.from_matrix(T[:3, :3]).as_quat()]

    def tcp(self) -> np.ndarray:
        pos, quat = p.getBasePositionAndOrientation(self.body, physicsClientId=self.cid)
        return pose_matrix(pos, quat)

    def joints(self) -> np.ndarray:
        return self._pose7(self.tcp())

    def ik(self, T_world_ee: np.ndarray, q_seed=None, iters: int = 1, tol_m: float = 0.0) -> IKResult:
        return IKResult(self._pose7(T_world_ee), 0.0, 0.0, True)

    def command_joints(self, q: np.ndarray) -> None:
        self.q_cmd = np.asarray(q, float)
        p.changeConstraint(self.cons, jointChildPivot=list(q[:3]), jointChildFrameOrientation=list(q[3:7]),
                           maxForce=400.0, physicsClientId=self.cid)

    def gripper_width(self) -> float:
        return float(sum(s[0] for s in p.getJointStates(self.body, [0, 1], physicsClientId=self.cid)))

    def finger_links(self) -> tuple[int, int]:
        return (0, 1)

    def self_mask(self, camera, depth: np.ndarray) -> None:
        """No self-filter model for the hand (the scripted demonstrator's embodiment): no self-mask."""
        return None

    def set_gripper(self, width_m: float) -> None:
        self.finger_target = float(np.clip(width_m / 2, 0.0, FINGER_OPEN_M))
        p.setJointMotorControlArray(self.body, [0, 1], p.POSITION_CONTROL, targetPositions=[self.finger_target] * 2,
                                    forces=[self.gripper_force_n] * 2, physicsClientId=self.cid)

    def close(self) -> None:
        pass


def install_hand(world) -> FloatingHand:
    """Replace the world's Franka by a floating hand at the Franka's TCP pose (same controller type)."""
    from bridgeact.runtime.control import PoseController

    T0 = world.robot.tcp()
    old = world.robot
    old.close()
    p.removeBody(old.body, physicsClientId=world.cid)
    hand = FloatingHand(world.cid, T0)
    world.robot = hand
    world.hand = hand
    world.controller = PoseController(hand, world.dt, world.controller.limits)
    world.labels = world._labels()
    return hand
