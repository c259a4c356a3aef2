"""Scenario data model (CONTRACTS §1) — pure Python, no pybullet.

`runtime.scenario.load_scenario` fills these from YAML after validating every
key; `runtime.world` builds a pybullet world from them; `agent/` reads the
objects to ground an instruction. Units: metres, degrees in `*_deg` fields,
world frame with z = 0 on the table top and the robot base at the origin
facing +x.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

# What a run uses when neither the command line nor the caller says otherwise (`RunOptions` and the
# CLI's run/do/regress flags both read it). flow "diffusion" is the shipped checkpoint (CONTRACTS §3).
RUN_DEFAULTS = {"policy": "affordance", "grounder": "rgbd", "flow": "diffusion", "embodiment": "franka",
                "renderer": "auto"}

SCENARIO_VERSION = 1

# type → default size parameters (metres). Every key is optional in YAML;
# unknown keys are errors. `footprint` gives the table-contact radius used for
# overlap and reach checks.
TYPE_SIZES: dict[str, dict[str, float]] = {
    "block": {"x": 0.045, "y": 0.045, "z": 0.045},
    "cup": {"radius": 0.032, "height": 0.09, "wall": 0.005},
    "mug": {"radius": 0.04, "height": 0.09, "wall": 0.005, "handle": 0.035},
    "bowl": {"radius": 0.075, "height": 0.05, "wall": 0.006},
    "plate": {"radius": 0.09, "height": 0.015},
    "basket": {"x": 0.18, "y": 0.14, "z": 0.08, "wall": 0.006},
    "bottle": {"radius": 0.03, "height": 0.2, "wall": 0.004},
    "oven": {"x": 0.3, "y": 0.4, "z": 0.3},
    "cabinet": {"x": 0.3, "y": 0.35, "z": 0.4},
    "drawer": {"x": 0.3, "y": 0.35, "z": 0.2},
    "knife": {"length": 0.22, "blade_height": 0.03},
    "fruit": {"radius": 0.035},
    "button": {"radius": 0.03, "height": 0.03},
    "hook": {"height": 0.3, "peg_length": 0.1},
}

# Default masses (kg) and lateral friction per type.
TYPE_MASS: dict[str, float] = {
    "block": 0.1, "cup": 0.12, "mug": 0.2, "bowl": 0.25, "plate": 0.3, "basket": 0.3,
    "bottle": 0.2, "oven": 8.0, "cabinet": 8.0, "drawer": 8.0, "knife": 0.08,
    "fruit": 0.15, "button": 0.5, "hook": 1.0,
}
DEFAULT_FRICTION = 0.9

NAMED_COLORS: dict[str, tuple[float, float, float]] = {
    "red": (0.85, 0.12, 0.1), "green": (0.15, 0.7, 0.2), "blue": (0.12, 0.3, 0.85),
    "yellow": (0.95, 0.85, 0.1), "orange": (0.98, 0.55, 0.1), "purple": (0.55, 0.2, 0.75),
    "pink": (0.95, 0.5, 0.7), "white": (0.95, 0.95, 0.95), "black": (0.08, 0.08, 0.08),
    "gray": (0.5, 0.5, 0.5), "grey": (0.5, 0.5, 0.5), "brown": (0.5, 0.3, 0.12),
    "cyan": (0.1, 0.8, 0.85), "magenta": (0.85, 0.1, 0.75),
}
TYPE_COLORS: dict[str, str] = {
    "block": "red", "cup": "blue", "mug": "white", "bowl": "yellow", "plate": "white",
    "basket": "brown", "bottle": "green", "oven": "gray", "cabinet": "brown",
    "drawer": "brown", "knife": "gray", "fruit": "red", "button": "red", "hook": "gray",
}
FRUIT_SHAPES = ("apple", "orange", "banana")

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


def footprint_radius(type_: str, size: dict[str, float]) -> float:
    """Radius (m) of the circle around the object's centre that it covers on the table."""
    if "radius" in size:
        r = size["radius"]
        if type_ == "mug":
            r += size.get("handle", 0.0)
        return r
    if type_ == "knife":
        return size["length"] / 2
    if type_ == "hook":
        return max(0.05, size["peg_length"])
    x, y = size.get("x", 0.05), size.get("y", 0.05)
    return 0.5 * (x * x + y * y) ** 0.5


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
class ObjectSpec:
    id: str
    type: str
    position: tuple[float, float, float]
    color: tuple[float, float, float]
    color_name: str | None = None  # the word the user wrote, or the type default
    yaw_deg: float = 0.0
    size: dict[str, float] = field(default_factory=dict)  # full dict, defaults filled
    mass: float | None = None
    friction: float = DEFAULT_FRICTION
    contents: dict[str, Any] | None = None  # {"particles": N}
    joint: dict[str, float] | None = None  # {"start": fraction}
    shape: str | None = None  # fruit: apple|orange|banana
    fixed: bool = False  # articulated furniture, hooks and buttons stand fixed


@dataclass
class RandomizeSpec:
    position_jitter_m: float = 0.0
    yaw_jitter_deg: float = 0.0


@dataclass
class Step:
    """One plan operation (CONTRACTS §2)."""

    op: str
    target: str
    tool: str | None = None
    region: str | None = None
    params: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"op": self.op, "target": self.target}
        if self.tool is not None:
            d["tool"] = self.tool
        if self.region is not None:
            d["region"] = self.region
        if self.params:
            d["params"] = dict(self.params)
        return d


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
