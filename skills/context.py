"""Shared per-run context for behaviours, and the sim-time timeout decorator."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, Protocol

import numpy as np
import py_trees
from py_trees.common import Status

from bridgeact.spec import SceneObject

if TYPE_CHECKING:  # type hints only
    from bridgeact.flow.base import FlowPredictor
    from bridgeact.grounding.base import Grounder, Observation


class Robot(Protocol):
    """What a skill may use of the robot: a real robot's interface — camera frames, its own joints, TCP
    and gripper, motion commands; nothing about objects (`bridgeact.runtime.interface.RobotInterface`
    implements it on the simulator)."""

    last_obs: "Observation | None"

    @property
    def sim_time(self) -> float: ...
    def observe(self) -> "Observation": ...
    def tcp(self) -> np.ndarray: ...  # T_world_ee (4, 4)
    def joints(self) -> np.ndarray: ...
    def gripper_width(self) -> float: ...
    def gripper_points(self, n: int = 32) -> np.ndarray: ...  # (n, 3) world points on the finger pads
    def move_to(self, T_world_ee: np.ndarray, speed: float = 1.0, check: bool = True) -> None: ...
    def reachable(self, T_world_ee: np.ndarray) -> bool: ...
    def reachable_chain(self, Ts: list[np.ndarray]) -> bool: ...
    def motion_done(self, tol_m: float = 0.004) -> bool: ...
    def commanded_tcp(self) -> np.ndarray: ...
    def hold(self) -> None: ...
    def set_gripper(self, width_m: float) -> None: ...


@dataclass
class SkillContext:
    """What a skill has: the robot (camera, its own joints, motion), the grounder, the flow predictor, and
    each object as the plan names it (`SceneObject`: id, type, colour word) — never the scenario's
    object specs (docs/runtime.md, "What the policy sees")."""

    robot: Robot
    grounder: "Grounder"
    flow: "FlowPredictor"
    objects: dict[str, SceneObject]
    seed: int = 0
    tracer: Any = None  # runtime.trace.Tracer or None
    recoveries: dict[int, list[str]] = field(default_factory=dict)
    events: list[dict[str, Any]] = field(default_factory=list)
    n_scene_points: int = 2048
    # object id → (Region, sim time) of its last successful grounding: a target the arm now
    # occludes is taken from memory (a recovery) — static targets do not move on their own.
    memory: dict[str, Any] = field(default_factory=dict)
    # object id → the user's words for it (the plan's target_phrase / tool_phrase): what is grounded
    phrases: dict[str, str] = field(default_factory=dict)
    _reader: Any = field(default=None, init=False, repr=False)  # read()'s blackboard client, made on first use

    def __post_init__(self) -> None:
        for oid, o in self.objects.items():
            if type(o) is not SceneObject or o.id != oid:
                raise ValueError(f"`objects` must map each id to its SceneObject (id, type, colour word), "
                                 f"got {type(o).__name__} for `{oid}`")

    def read(self, key: str, default: Any = None) -> Any:
        """A blackboard key read from outside a behaviour (an op's post-condition, a check) through
        one READ client that declares each key it is asked for, so the reads show in py-trees'
        blackboard activity like a behaviour's."""
        if self._reader is None:
            self._reader = py_trees.blackboard.Client(name="post-conditions")
        bb = self._reader
        if not bb.is_registered(key):
            bb.register_key(key=key, access=py_trees.common.Access.READ)
        try:
            return bb.get(key)
        except KeyError:
            return default

    def text(self, oid: str) -> str:
        """The phrase grounded for this object: the plan's ("the cup on the left"), else "red cup"."""
        if oid in self.phrases:
            return self.phrases[oid]
        o = self.objects[oid]
        return f"{o.color_name} {o.type}" if o.color_name else o.type

    def recover(self, step: int, what: str) -> None:
        self.recoveries.setdefault(step, []).append(what)
        self.event(step, f"recovery: {what}", "WARN")

    def event(self, step: int, text: str, level: str = "INFO") -> None:
        self.events.append({"step": step, "sim_time_s": round(self.robot.sim_time, 3), "text": text, "level": level})
        if self.tracer is not None:
            self.tracer.log_event(f"/events/step{step}", text, level)


class SimTimeout(py_trees.decorators.Decorator):
    """Like py_trees' Timeout, but on simulated time (py_trees' own uses wall time)."""

    def __init__(self, name: str, child: py_trees.behaviour.Behaviour, duration_s: float,
                 clock: Callable[[], float]) -> None:
        super().__init__(name=name, child=child)
        if not duration_s > 0:
            raise ValueError(f"`duration_s` must be > 0, got {duration_s}")
        self.duration_s, self.clock = duration_s, clock
        self.finish_time = 0.0

    def initialise(self) -> None:
        self.finish_time = self.clock() + self.duration_s
        self.feedback_message = ""

    def update(self) -> Status:
        now = self.clock()
        if self.decorated.status == Status.RUNNING and now >= self.finish_time:
            self.feedback_message = f"timed out after {self.duration_s:g} s of simulated time"
            self.decorated.stop(Status.INVALID)
            return Status.FAILURE
        return self.decorated.status
