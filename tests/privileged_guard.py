"""A simulator wrapper that raises on any privileged query made from the policy's side of a run.

`Boundary.install(monkeypatch)` wraps, for the test's duration:
- every pybullet function: on a world's own physics client, while armed, only the robot's own joint and
  link reads and motor commands pass; any other call (a non-robot body's pose, AABB, joints, velocity,
  shape or dynamics, contacts, closest points, rays, a camera render, a reset or a force) raises. The
  robot's model clients (the IK shadow, the self-filter's copy) are not the world's and pass.
- `World`'s privileged accessors (object_pose, object_aabb, contacts, in_gripper, object_poses, observe)
  and attributes (objects, labels, scn, initial_pose, body_to_id, the monitors, the table's body id);
- the segmentation channel (`runtime.interface.Segmentation`) and the robot interface's fault injector;
- `RobotInterface.observe`: the camera and fault simulation inside it are the world's side (disarmed);
  the observation it returns must carry no segmentation and no labels.

It is armed while the policy builds its tree and while the tree ticks or stops (`SimTimeout.tick_once`,
`SimTimeout.stop` — the executor's root), and disarmed for the executor's own work between ticks:
physics, fault injection, tracing, the success predicates. Each violation is recorded (`violations`,
naming the accessor and the policy's line that asked) and raised as `PrivilegedAccess`, which ends the run.
"""
from __future__ import annotations

import functools
import traceback
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable, Iterator

ROOT = Path(__file__).resolve().parents[1]
POLICY_CODE = tuple(str(ROOT / d) + "/" for d in ("skills", "grounding", "flow", "agent"))
# pybullet calls a robot may make of its own body on the world's client (its encoders, its motors)
ROBOT_OWN = {"getJointState", "getJointStates", "getLinkState", "getLinkStates", "getJointInfo", "getNumJoints",
             "setJointMotorControl2", "setJointMotorControlArray"}
# pybullet names that are not queries of a simulation (constants, client bookkeeping) are left unwrapped
UNWRAPPED = {"error", "connect", "disconnect", "isConnected", "getConnectionInfo", "isNumpyEnabled",
             "computeViewMatrix", "computeProjectionMatrixFOV", "computeProjectionMatrix",
             "computeViewMatrixFromYawPitchRoll", "getQuaternionFromEuler", "getEulerFromQuaternion",
             "getMatrixFromQuaternion", "multiplyTransforms", "invertTransform", "getDifferenceQuaternion",
             "getAxisAngleFromQuaternion", "getQuaternionSlerp", "getAPIVersion"}
WORLD_METHODS = ("object_pose", "object_aabb", "contacts", "in_gripper", "object_poses", "observe")
WORLD_ATTRS = frozenset({"objects", "labels", "scn", "initial_pose", "body_to_id", "_monitored", "table"})


class PrivilegedAccess(BaseException):
    """Not an Exception: the skills' `except Exception` (an unreachable pose fails the step) cannot swallow it;
    it ends the run and reaches the test."""


def _caller() -> str:
    """The innermost line of the policy's code (skills/, grounding/, flow/, agent/) on the stack."""
    for fr in reversed(traceback.extract_stack()):
        if fr.filename.startswith(POLICY_CODE):
            return f"{Path(fr.filename).relative_to(ROOT)}:{fr.lineno} ({fr.name})"
    return "outside the policy's code"


class Boundary:
    def __init__(self) -> None:
        self.armed = 0  # > 0: the policy's side
        self.world_side = 0  # > 0: inside the world's own work within a tick (the camera, faults)
        self.worlds: dict[int, int] = {}  # world physics client → the robot's body id on it
        self.violations: list[str] = []
        self.checked = {"ticks": 0, "robot_calls": 0, "observations": 0}

    # --- arming -------------------------------------------------------------
    @contextmanager
    def policy_side(self) -> Iterator[None]:
        self.armed += 1
        try:
            yield
        finally:
            self.armed -= 1

    @contextmanager
    def worlds_side(self) -> Iterator[None]:
        self.world_side += 1
        try:
            yield
        finally:
            self.world_side -= 1

    @property
    def active(self) -> bool:
        return self.armed > 0 and self.world_side == 0

    def deny(self, what: str) -> None:
        msg = f"{what}, read by the policy at {_caller()}"
        self.violations.append(msg)
        raise PrivilegedAccess(msg)

    # --- the wrappers -----------------------------------------------------------
    def _pybullet(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        @functools.wraps(fn)
        def call(*args: Any, **kwargs: Any) -> Any:
            if self.active:
                cid = kwargs.get("physicsClientId", 0)
                if cid in self.worlds:
                    body = args[0] if args else kwargs.get("bodyUniqueId", kwargs.get("bodyA"))
                    if name in ROBOT_OWN and body == self.worlds[cid]:
                        self.checked["robot_calls"] += 1
                    else:
                        self.deny(f"pybullet.{name}(body {body}) on the world's client")
            return fn(*args, **kwargs)
        return call

    def _method(self, label: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        @functools.wraps(fn)
        def call(*args: Any, **kwargs: Any) -> Any:
            if self.active:
                self.deny(label)
            return fn(*args, **kwargs)
        return call

    def install(self, monkeypatch: Any) -> "Boundary":
        import pybullet

        from bridgeact.runtime import interface, policies, world
        from bridgeact.skills.context import SimTimeout

        for name in dir(pybullet):
            fn = getattr(pybullet, name)
            if callable(fn) and not name.startswith("_") and name not in UNWRAPPED and not isinstance(fn, type):
                monkeypatch.setattr(pybullet, name, self._pybullet(name, fn))
        for name in WORLD_METHODS:
            monkeypatch.setattr(world.World, name, self._method(f"World.{name}()", getattr(world.World, name)))
        self._guard_attrs(monkeypatch, world.World, WORLD_ATTRS, "World")
        self._guard_attrs(monkeypatch, interface.RobotInterface, {"faults", "_segmentation"}, "RobotInterface")
        monkeypatch.setattr(interface.Segmentation, "__call__",
                            self._method("the segmentation channel", interface.Segmentation.__call__))
        self._wrap_world_init(monkeypatch, world.World)
        self._wrap_observe(monkeypatch, interface.RobotInterface)
        self._wrap_policy(monkeypatch, policies, SimTimeout)
        return self

    def _guard_attrs(self, monkeypatch: Any, cls: type, names: frozenset[str] | set[str], label: str) -> None:
        base = cls.__getattribute__

        def get(obj: Any, name: str) -> Any:
            if name in names and self.active:
                self.deny(f"{label}.{name}")
            return base(obj, name)
        monkeypatch.setattr(cls, "__getattribute__", get)

    def _wrap_world_init(self, monkeypatch: Any, cls: type) -> None:
        """Note each world's client and robot body while it is open (a closed client's id may be reused)."""
        init, close = cls.__init__, cls.close

        def opened(w: Any, *args: Any, **kwargs: Any) -> None:
            init(w, *args, **kwargs)
            self.worlds[w.cid] = w.robot.body

        def closed(w: Any) -> None:
            self.worlds.pop(w.cid, None)
            close(w)
        monkeypatch.setattr(cls, "__init__", opened)
        monkeypatch.setattr(cls, "close", closed)

    def _wrap_observe(self, monkeypatch: Any, cls: type) -> None:
        observe = cls.observe

        def wrapped(robot: Any) -> Any:
            with self.worlds_side():  # the simulated camera and its faults: the world's side
                obs = observe(robot)
            if self.active:
                self.checked["observations"] += 1
                if obs.seg is not None or obs.labels is not None:
                    self.deny("an observation carrying the segmentation or its labels")
            return obs
        monkeypatch.setattr(cls, "observe", wrapped)

    def _wrap_policy(self, monkeypatch: Any, policies: Any, timeout_cls: type) -> None:
        get_policy, tick_once, stop = policies.get_policy, timeout_cls.tick_once, timeout_cls.stop

        def guarded_policy(name: str) -> Callable[..., Any]:
            build = get_policy(name)

            def build_guarded(ctx: Any, steps: Any, world: Any, **kwargs: Any) -> Any:
                if world is not None:
                    self.violations.append(f"policy `{name}` was handed the world")
                with self.policy_side():
                    return build(ctx, steps, world, **kwargs)
            return build_guarded

        def guarded_tick(node: Any) -> None:
            self.checked["ticks"] += 1
            with self.policy_side():
                tick_once(node)

        def guarded_stop(node: Any, *args: Any, **kwargs: Any) -> None:
            with self.policy_side():
                stop(node, *args, **kwargs)
        monkeypatch.setattr(policies, "get_policy", guarded_policy)
        monkeypatch.setattr(timeout_cls, "tick_once", guarded_tick)
        monkeypatch.setattr(timeout_cls, "stop", guarded_stop)
