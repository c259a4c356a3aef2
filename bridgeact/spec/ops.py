"""The ops' vocabulary: what an op and its parameters are (`OpSpec`, `ParamSpec`), and the ten affordances
the flow model learns with the parameters that scale their motion (`AFFORDANCES`).

Each op is one plugin module (skills/ops/<op>.py) that declares its `OpSpec`; the planner and the plan
validator (agent/) read the specs through the op registry (`bridgeact.skills.registry.OPS`). The
parameters of the ten affordances live here, below the flow layer, because the keypoint baseline and
the data engine read their defaults too: a default is written once, in its `ParamSpec`, and every
consumer reads it through `OpSpec.resolve` / `OpSpec.value` (or `affordance_params` in the flow layer).

Roles follow the paper: single-object ops (open, close, pickup, push, pull, press) have only a
`target` (the gripper is the tool); object-to-object ops (pour, cut, hang_on, place) name the held
`tool` and the `target` it acts on. `grasp` is the executor's own op: no flow, no parameters.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping


@dataclass(frozen=True)
class ParamSpec:
    """One op parameter: name, python type (float or str), default, inclusive bounds or choices, help."""

    name: str
    type: type
    default: Any
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] | None = None
    help: str = ""

    def __post_init__(self) -> None:
        if self.type not in (float, str):
            raise ValueError(f"`type` of parameter `{self.name}` must be float or str, got {self.type!r}")
        if self.type is float:
            if not isinstance(self.default, (int, float)) or not math.isfinite(self.default):
                raise ValueError(f"`default` of `{self.name}` must be a finite number, got {self.default!r}")
            if (self.low is not None and self.default < self.low) or (self.high is not None and self.default > self.high):
                raise ValueError(f"`default` of `{self.name}` must be in [{self.low}, {self.high}], got {self.default}")
        if self.choices is not None and self.default not in self.choices:
            raise ValueError(f"`default` of `{self.name}` must be one of {self.choices}, got {self.default!r}")


@dataclass(frozen=True)
class OpSpec:
    """What an operation is, as the planner, the validator and the executor see it.

    holds: which role must be in the gripper before the op runs ("tool", "target" or None); the
      canonicaliser inserts `grasp(target=<that id>)`.
    releases: whether the gripper is empty after the op.
    region: the part a grasp for this op takes by default (e.g. "handle").
    turns: whether the op's motion is a turn of the held tool (pour tilts the container): the flow's
      rotation of the tool rows is executed as predicted, not dropped as noise when small against the
      rigid fit's residual.
    """

    name: str
    kind: str  # "single" | "o2o"
    target_types: tuple[str, ...]
    tool_types: tuple[str, ...] = ()
    holds: str | None = None
    releases: bool = False
    params: tuple[ParamSpec, ...] = ()
    region: str | None = None
    description: str = ""
    aliases: tuple[str, ...] = ()
    turns: bool = False

    def __post_init__(self) -> None:
        if self.kind not in ("single", "o2o"):
            raise ValueError(f"`kind` must be 'single' or 'o2o', got {self.kind!r}")
        if self.kind == "o2o" and not self.tool_types:
            raise ValueError(f"o2o op `{self.name}` must list tool_types")
        if self.holds not in (None, "tool", "target"):
            raise ValueError(f"`holds` must be None, 'tool' or 'target', got {self.holds!r}")
        if self.turns and not (self.kind == "o2o" and self.holds == "tool"):
            raise ValueError(f"`turns` needs a held tool (kind 'o2o', holds 'tool'), got op `{self.name}`")
        names = [p.name for p in self.params]
        if len(set(names)) != len(names):
            raise ValueError(f"`params` of op `{self.name}` must have distinct names, got {names}")

    @property
    def needs_tool(self) -> bool:
        return self.kind == "o2o"

    def param(self, name: str) -> ParamSpec | None:
        return next((p for p in self.params if p.name == name), None)

    def resolve(self, given: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """Every parameter of the op: the step's values where it gives them, else the spec's defaults."""
        return {**{p.name: p.default for p in self.params}, **dict(given or {})}

    def value(self, given: Mapping[str, Any] | None, name: str) -> Any:
        """One parameter's value for a step (`given`: its params), the spec's default where it gives none."""
        if self.param(name) is None:
            raise KeyError(f"op `{self.name}` has no parameter `{name}`")
        return self.resolve(given)[name]


_P = ParamSpec

_JOINT_AIM = _P("aim", str, "joint", choices=("joint", "flow"),
                help="the held hand on the joint's seen path at least a stride per prediction toward the goal "
                     "(a drawer: its slide across the handle bar, 5 cm; a hinged door: its arc about the seen "
                     "hinge, 8°), or where the flow puts it (a drawer in the horizontal plane, a door on its arc)")

# The ten affordances the flow model learns (every op but `grasp`), in the order the planner lists them,
# each with the parameters that scale its motion.
AFFORDANCES: dict[str, tuple[ParamSpec, ...]] = {
    "pickup": (_P("height_m", float, 0.15, 0.03, 0.4, help="lift height"),
               _P("lift", str, "height", choices=("height", "flow"),
                  help="how high the lift ends: the seen bottom up by `height_m` (the flow's waypoints "
                       "raised where they end short of it), or where the flow puts it")),
    "place": (_P("aim", str, "target", choices=("target", "flow"),
                 help="where the carry ends: over the seen target's centre (the flow's waypoints shifted "
                      "there, held above the target's top until over it), or where the flow puts it"),),
    "open": (_P("fraction", float, 0.8, 0.05, 1.0, help="joint fraction to reach"), _JOINT_AIM),
    "close": (_P("fraction", float, 0.05, 0.0, 0.95, help="joint fraction to reach"), _JOINT_AIM),
    "push": (_P("distance_m", float, 0.1, 0.01, 0.4, help="how far the target moves"),
             _P("direction", str, "away_from_robot", choices=("away_from_robot", "toward_robot", "left", "right"),
                help="the way the target is pushed"),
             _P("aim", str, "direction", choices=("direction", "flow"),
                help="which way the hand slides: along `direction` as far as the flow moves it, or where "
                     "the flow moves it on the table")),
    "pull": (_P("distance_m", float, 0.12, 0.01, 0.4, help="how far the target comes toward the robot"),
             _P("aim", str, "slide", choices=("slide", "flow"),
                help="the hand on the pull's seen line (a drawer's slide across its handle bar, else toward "
                     "the robot) at least 5 cm per prediction, or in the horizontal plane where the flow puts it")),
    "pour": (_P("angle_deg", float, 110.0, 45.0, 160.0, help="tilt angle"),
             _P("aim", str, "target", choices=("target", "flow"),
                help="where the lip ends: over the seen target's near side (the flow's waypoints shifted "
                     "there), or where the flow puts it"),
             _P("tilt", str, "angle", choices=("angle", "flow"),
                help="how the held container turns: with its lip over the target, toward it about the lip "
                     "by at least 30° per prediction until `angle_deg` (the flow's faster tilt kept), or the "
                     "flow's own rotation")),
    "press": (),
    "hang_on": (_P("heading", str, "peg", choices=("peg", "flow"),
                   help="the held mug's heading: turned so its handle ring's hole lies along the peg "
                        "(perceived), or the flow's own rotation"),
                _P("approach", str, "peg", choices=("peg", "flow"),
                   help="the ring's hole along the hang's seen path (up over the stopper, to in front of the "
                        "tip, along the peg past the stopper, down onto it) at least 8 cm per prediction, or "
                        "where the flow carries it"),
                _P("aim", str, "peg", choices=("peg", "flow"),
                   help="near the peg, the ring's hole held on the peg's line (across and in height; "
                        "the flow decides how far along), or where the flow puts it")),
    "cut": (_P("aim", str, "target", choices=("target", "flow"),
               help="where the blade comes down: through the seen target's centre (the flow's stroke "
                    "shifted across the blade, and along it into 30-80 % of the blade; beside the target, "
                    "the blade kept above its top, so it comes onto it from above), or where the flow puts it"),
            _P("stroke", str, "through", choices=("through", "flow"),
               help="how deep the stroke goes: over the seen target, the blade's edge lowered at least 3 cm per "
                    "prediction down to 10 % of the target's seen height above its support plane, or as deep as "
                    "the flow takes it")),
}

# open / close of a drawer (not a hinged door): how far the hand pulls it out or pushes it in, along the
# slide; its `fraction` is the scripted demonstrator's goal, the affordance skill moves this far
DRAWER_TRAVEL_M = 0.15


def affordance_params(op: str, given: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Every parameter of the affordance `op`: the given values, else the defaults above (the flow layer's
    view; `OpSpec.resolve` is the same for the op plugins, which declare these parameters)."""
    if op not in AFFORDANCES:
        raise KeyError(f"`{op}` is not an affordance; known: {', '.join(AFFORDANCES)}")
    return {**{p.name: p.default for p in AFFORDANCES[op]}, **dict(given or {})}
