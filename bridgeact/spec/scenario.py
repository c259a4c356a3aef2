"""Scenario data model (docs/contracts.md, "Scenario YAML") — pure Python, no pybullet.

`runtime.scenario.load_scenario` fills these from YAML after validating every
key; `runtime.world` builds a pybullet world from them; `agent/` reads the
objects to ground an instruction. Units: metres, degrees in `*_deg` fields,
world frame with z = 0 on the table top and the robot base at the origin
facing +x.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from bridgeact.spec.catalogue import DEFAULT_FRICTION
from bridgeact.spec.plan import Step

SCENARIO_VERSION = 1

# predicate → (required keys, optional keys)
PREDICATES: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "lifted": (("what",), ("min_height_m",)),
    "on": (("what", "support"), ()),
    "inside": (("what", "container"), ()),
    "fraction_inside": (("what", "container", "at_least"), ()),
    "joint_fraction": (("what",), ("at_least", "at_most")),
    "moved": (("what", "direction", "min_distance_m"), ()),
    "pressed": (("what",), ()),
    "cut": (("what",), ()),
    "hung": (("what", "on"), ()),
    "upright": (("what",), ("max_tilt_deg",)),
    "held": (("what",), ()),
}
DIRECTION_WORDS = ("toward_robot", "away_from_robot", "left", "right")


@dataclass
class CameraSpec:
    position: tuple[float, float, float] = (1.1, 0.0, 0.7)
    look_at: tuple[float, float, float] = (0.5, 0.0, 0.05)
    width: int = 320
    height: int = 240
    fov_deg: float = 58.0
    depth_noise_m: float = 0.0
    near: float = 0.05
    far: float = 3.0


@dataclass
class LightSpec:
    """The scene's light for the camera images: `direction` (unit vector from the table toward the
    light, world frame) and the renderer's ambient / diffuse shares."""

    direction: tuple[float, float, float] = (0.0, 0.0, 1.0)
    ambient: float = 0.6
    diffuse: float = 0.35


@dataclass
class ObjectSpec:
    id: str
    type: str
    position: tuple[float, float, float]
    color: tuple[float, float, float]
    color_name: str | None = None  # the word the user wrote, the type default, or the nearest word to an rgb list
    yaw_deg: float = 0.0
    size: dict[str, float] = field(default_factory=dict)  # full dict, defaults filled
    mass: float | None = None
    friction: float = DEFAULT_FRICTION
    contents: dict[str, Any] | None = None  # {"particles": N}
    joint: dict[str, float] | None = None  # {"start": fraction}
    shape: str | None = None  # fruit: apple|orange|banana
    fixed: bool = False  # articulated furniture, hooks and buttons stand fixed

    def scene_object(self) -> "SceneObject":
        """What the default policy is told of this object: its id, type and colour word."""
        return SceneObject(self.id, self.type, self.color_name)


@dataclass(frozen=True)
class SceneObject:
    """An object as the plan names it — all the default policy knows of it besides the camera: no
    pose, size, yaw, joint value, contents, mass or shape (those are the scenario's, the world's side)."""

    id: str
    type: str
    color_name: str | None = None

    def __post_init__(self) -> None:
        for key in ("id", "type"):
            if not isinstance(getattr(self, key), str) or not getattr(self, key):
                raise ValueError(f"`{key}` must be a non-empty string, got {getattr(self, key)!r}")
        if self.color_name is not None and not isinstance(self.color_name, str):
            raise ValueError(f"`color_name` must be a string or None, got {self.color_name!r}")


@dataclass
class RandomizeSpec:
    position_jitter_m: float = 0.0
    yaw_jitter_deg: float = 0.0


@dataclass
class PredicateSpec:
    predicate: str
    args: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        return {"predicate": self.predicate, **self.args}


@dataclass
class Scenario:
    name: str
    objects: list[ObjectSpec]
    version: int = SCENARIO_VERSION
    description: str = ""
    seed: int = 0
    camera: CameraSpec = field(default_factory=CameraSpec)
    light: LightSpec | None = None  # None: the renderer's default light
    randomize: RandomizeSpec = field(default_factory=RandomizeSpec)
    instruction: str | None = None
    steps: list[Step] | None = None
    success: list[PredicateSpec] = field(default_factory=list)
    time_s: float = 60.0
    faults: list[Any] = field(default_factory=list)  # runtime.faults.Fault
    path: str = "<memory>"

    def object(self, oid: str) -> ObjectSpec:
        for o in self.objects:
            if o.id == oid:
                return o
        raise KeyError(oid)

    @property
    def ids(self) -> list[str]:
        return [o.id for o in self.objects]
