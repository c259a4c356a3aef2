"""The simulated world: table, Franka, catalogue objects, camera, physics clock.

Built from a (randomised) `Scenario`. Physics runs at 240 Hz; every physics
step first advances the Ruckig controller, then steps pybullet. Everything a
real robot could not know (object poses, labels) is reached only through
`World` methods the oracle grounder, the scripted policy and the success
predicates use.
"""
from __future__ import annotations

import numpy as np
from bridgeact.runtime._pb import p, pybullet_data, quiet


from bridgeact.grounding.base import Observation
from bridgeact.runtime.camera import Camera, load_egl
from bridgeact.runtime.control import Limits, PoseController
from bridgeact.runtime.objects import BUILDERS, Built
from bridgeact.runtime.robot import Panda, pose_matrix
from bridgeact.spec import Scenario

PHYSICS_HZ = 240
MONITOR_EVERY = 4  # physics steps between object monitors (60 Hz)
TABLE_COLOR = [0.72, 0.62, 0.5, 1.0]


class WorldError(RuntimeError):
    pass


class World:
    def __init__(self, scn: Scenario, seed: int = 0, renderer: str = "auto",
                 limits: Limits | None = None) -> None:
        self.scn, self.seed = scn, seed
        self.cid = p.connect(p.DIRECT)
        cid = self.cid
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=cid)
        p.setGravity(0, 0, -9.81, physicsClientId=cid)
        self.dt = 1.0 / PHYSICS_HZ
        p.setPhysicsEngineParameter(fixedTimeStep=self.dt, numSolverIterations=80,
                                    deterministicOverlappingPairs=1, physicsClientId=cid)
        if renderer == "auto":
            # TinyRenderer is faster than EGL-on-llvmpipe up to 320×240, and the EGL plugin cannot
            # draw visuals built from raw vertices (the fruit meshes): use EGL only past both.
            big = scn.camera.width * scn.camera.height > 320 * 240
            renderer = "egl" if big and not any(o.type == "fruit" for o in scn.objects) else "tiny"
        self.egl = renderer == "egl" and load_egl(cid)
        if renderer == "egl" and not self.egl:
            raise WorldError("the EGL renderer plugin did not load; use --renderer tiny")
        half = [0.75, 0.8, 0.02]
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=cid)
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=TABLE_COLOR, physicsClientId=cid)
        self.table = p.createMultiBody(0, col, vis, [0.45, 0.0, -half[2]], physicsClientId=cid)
        p.changeDynamics(self.table, -1, lateralFriction=0.8, physicsClientId=cid)
        self.robot = Panda(cid)
        self.objects: dict[str, Built] = {}
        for spec in scn.objects:
            if spec.type not in BUILDERS:
                raise WorldError(f"object `{spec.id}`: type `{spec.type}` is in the catalogue but not "
                                 f"built by this version (built: {', '.join(BUILDERS)})")
            self.objects[spec.id] = BUILDERS[spec.type](spec, cid)
        self.body_to_id = {b.body: oid for oid, b in self.objects.items()}
        self._monitored = [b for b in self.objects.values() if b.monitor is not None]
        self.labels = self._labels()
        self.rng = np.random.default_rng(seed)
        self.camera = Camera(scn.camera, cid, self.egl, np.random.default_rng(seed + 7919), scn.light)
        self.controller = PoseController(self.robot, self.dt, limits)
        self.sim_time = 0.0
        self.steps = 0
        self.settle(0.3)
        self.initial_pose = {oid: self.object_pose(oid) for oid in self.objects}

    # --- clock -------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        for _ in range(n):
            self.controller.step()
            p.stepSimulation(physicsClientId=self.cid)
            self.steps += 1
            self.sim_time = self.steps * self.dt
            if self.steps % MONITOR_EVERY == 0:
                for b in self._monitored:
                    b.monitor(b, self.cid)
                    if b.state.pop("relabel", False):  # a monitor replaced bodies (fruit split)
                        self.labels = self._labels()
                        self.body_to_id = {x.body: oid for oid, x in self.objects.items()}

    def settle(self, seconds: float) -> None:
        self.step(int(round(seconds * PHYSICS_HZ)))

    # --- observation -----------------------------------------------------------
    def observe(self) -> Observation:
        """The camera's whole frame: rgb, depth, the segmentation and its labels (privileged: the data
        engine, fault injection and the oracle's channel read them; `RobotInterface.observe` hands a policy
        the frame without them) and the robot's self-mask from its own model at its measured joints
        (`robot.self_mask`; None for a robot without a model, the floating hand)."""
        frame = self.camera.capture(self.sim_time, self.labels)
        frame.self_mask = self.robot.self_mask(self.camera, frame.depth)
        return frame

    def _labels(self) -> dict[int, str]:
        labels = {self.table: "table"}
        for link in range(-1, p.getNumJoints(self.robot.body, physicsClientId=self.cid)):
            labels[self.robot.body + ((link + 1) << 24)] = getattr(self.robot, "label", "robot")
        for oid, b in self.objects.items():
            for part, link in b.parts.items():
                labels[b.body + ((link + 1) << 24)] = oid if part == "body" else f"{oid}/{part}"
            for body in b.extra_bodies:  # particles ("<id>/contents"), fruit halves ("<id>")
                labels[body] = b.state.get("extra_labels", {}).get(body, f"{oid}/contents")
        return labels

    # --- privileged state (oracle, scripted policy, predicates only) -------
    def object_pose(self, oid: str) -> np.ndarray:
        pos, quat = p.getBasePositionAndOrientation(self.objects[oid].body, physicsClientId=self.cid)
        return pose_matrix(pos, quat)

    def object_aabb(self, oid: str) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = p.getAABB(self.objects[oid].body, -1, physicsClientId=self.cid)
        return np.array(lo), np.array(hi)

    def contacts(self, oid: str, other: int, link: int | None = None) -> int:
        kw = {} if link is None else {"linkIndexB": link}
        return len(p.getContactPoints(self.objects[oid].body, other, physicsClientId=self.cid, **kw))

    def in_gripper(self, oid: str) -> bool:
        """Both fingers touch the object (privileged)."""
        r = self.robot.body
        return all(self.contacts(oid, r, link) > 0 for link in self.robot.finger_links())

    def object_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        out = {}
        for oid, b in self.objects.items():
            pos, quat = p.getBasePositionAndOrientation(b.body, physicsClientId=self.cid)
            out[oid] = (np.array(pos), np.array(quat))
        return out

    def close(self) -> None:
        self.robot.close()
        try:
            with quiet():
                p.disconnect(self.cid)
        except p.error:
            pass
