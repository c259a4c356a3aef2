"""The scenario format as a JSON Schema (draft-07), built from the loader's own tables.

The loader (runtime/scenario*.py, runtime/faults.py, agent/plan.py) is the one definition of the format:
its key lists, ranges, object catalogue, predicates, fault types and the skill registry's ops and step
parameters. `scenario_schema()` turns those tables into a schema for editors (completion, hover,
red squiggles), published as docs/scenario.schema.json:

    python -m bridgeact.runtime.scenario_schema --write docs/scenario.schema.json

What a schema cannot say — an id that must name an object of the scene, footprints that must not
overlap, the arm's reach — is still checked by the loader only; the loader is authoritative.
"""
from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from typing import Any, Sequence

from bridgeact.agent.plan import STEP_KEYS
from bridgeact.skills.registry import OPS, op_specs
from bridgeact.spec import (
    DIRECTION_WORDS, FRUIT_SHAPES, NAMED_COLORS, PREDICATES, SCENARIO_VERSION, TYPE_MASS, TYPE_SIZES, CameraSpec,
    LightSpec,
)
from bridgeact.runtime.faults import FAULT_KEYS
from bridgeact.runtime.scenario import LIMITS_KEYS, NAME_RE, SEED_MAX, TIME_RANGE_S, TOP_KEYS, TOP_REQUIRED
from bridgeact.runtime.scenario_objects import (
    CAMERA_INT_RANGES, CAMERA_KEYS, CAMERA_RANGES, ID_RE, JOINT_RANGE, LIGHT_KEYS, LIGHT_RANGES, OBJECT_KEYS,
    OBJECT_RANGES, OBJECT_REQUIRED, PARTICLES_RANGE, RANDOMIZE_KEYS, RANDOMIZE_RANGES, SCENE_KEYS, SIZE_RANGE, TYPE_ONLY_KEYS, Z_RANGE_M,
)
from bridgeact.runtime.scenario_success import PREDICATE_RANGES
from bridgeact.spec.catalogue import DEFAULT_FRICTION

SCHEMA_URL = "http://json-schema.org/draft-07/schema#"
FAULT_RANGES = {"at_s": (0, 3600, False, False), "from_s": (0, 3600, False, False), "to_s": (0, 3600, False, False),
                "fraction": (0, 1, True, False)}


def _num(rng: Sequence[Any] | None = None, **extra: Any) -> dict[str, Any]:
    """A number schema for the loader's (low, high, low_open, high_open) range."""
    s: dict[str, Any] = {"type": "number", **extra}
    if rng is not None:
        lo, hi, lo_open, hi_open = rng
        s["exclusiveMinimum" if lo_open else "minimum"] = lo
        s["exclusiveMaximum" if hi_open else "maximum"] = hi
    return s


def _int(lo: int, hi: int, **extra: Any) -> dict[str, Any]:
    return {"type": "integer", "minimum": lo, "maximum": hi, **extra}


def _obj(props: dict[str, Any], required: Sequence[str] = (), **extra: Any) -> dict[str, Any]:
    s: dict[str, Any] = {"type": "object", "additionalProperties": False, "properties": props, **extra}
    if required:
        s["required"] = list(required)
    return s


def _vec3(description: str, z: Sequence[float] | None = None) -> dict[str, Any]:
    items = [_num(), _num(), _num() if z is None else {"type": "number", "minimum": z[0], "maximum": z[1]}]
    return {"type": "array", "items": items, "minItems": 3, "maxItems": 3, "description": description}


def _when(key: str, values: Sequence[str], then: dict[str, Any]) -> dict[str, Any]:
    const = {"const": values[0]} if len(values) == 1 else {"enum": list(values)}
    return {"if": {"properties": {key: const}, "required": [key]}, "then": then}


def _camera() -> dict[str, Any]:
    d = asdict(CameraSpec())
    props: dict[str, Any] = {"position": _vec3("camera position (m, world frame)"),
                             "look_at": _vec3("the point the camera looks at (m)")}
    for k in CAMERA_KEYS:
        if k in CAMERA_INT_RANGES:
            props[k] = _int(*CAMERA_INT_RANGES[k], default=d[k])
        elif k in CAMERA_RANGES:
            props[k] = _num(CAMERA_RANGES[k], default=d[k])
        else:
            props[k]["default"] = list(d[k])
    return _obj(props, description="the RGB-D camera (pinhole); all keys optional")


def _light() -> dict[str, Any]:
    d = asdict(LightSpec())
    props: dict[str, Any] = {"direction": _vec3("from the table toward the light (world frame; not all zero)")}
    for k in LIGHT_KEYS[1:]:
        props[k] = _num(LIGHT_RANGES[k], default=d[k])
    return _obj(props, ("direction",), description="the light the camera images are rendered with (default: the "
                "renderer's)")


def _object() -> dict[str, Any]:
    colour = {"oneOf": [{"type": "string", "enum": list(NAMED_COLORS)},
                        {"type": "array", "items": {"type": "number", "minimum": 0, "maximum": 1},
                         "minItems": 3, "maxItems": 3}],
              "description": "a colour name or [r, g, b] in 0..1 (default: the type's colour)"}
    props: dict[str, Any] = {
        "id": {"type": "string", "pattern": ID_RE.pattern, "description": "unique id the steps and predicates use",
               "examples": ["cup"]},
        "type": {"type": "string", "enum": list(TYPE_SIZES)},
        "color": colour,
        "position": _vec3("object centre on the table (m); z = 0 is the table top", Z_RANGE_M),
        "yaw_deg": _num(OBJECT_RANGES["yaw_deg"], default=0.0),
        "size": {"type": "object", "description": "size parameters of the type (m); each optional"},
        "contents": _obj({"particles": _int(*PARTICLES_RANGE)}, ("particles",),
                         description="containers: particles inside at the start"),
        "joint": _obj({"start": _num(JOINT_RANGE, default=0.0)},
                      description="articulated furniture: the joint's start fraction (0 closed, 1 open)"),
        "shape": {"type": "string", "enum": list(FRUIT_SHAPES), "default": FRUIT_SHAPES[0]},
        "mass": _num(OBJECT_RANGES["mass"], description="kg (default: the type's)"),
        "friction": _num(OBJECT_RANGES["friction"], default=DEFAULT_FRICTION),
    }
    assert list(props) == list(OBJECT_KEYS), "every object key has a schema"
    rules = []
    for t, sizes in TYPE_SIZES.items():
        size = _obj({k: _num(SIZE_RANGE, default=v) for k, v in sizes.items()})
        then: dict[str, Any] = {"properties": {"size": size, "mass": {"default": TYPE_MASS[t]}}}
        banned = [k for k, types in TYPE_ONLY_KEYS.items() if t not in types]
        if banned:
            then["not"] = {"anyOf": [{"required": [k]} for k in banned]}
        rules.append(_when("type", [t], then))
    return _obj(props, OBJECT_REQUIRED, allOf=rules)


def _step() -> dict[str, Any]:
    rules = []
    specs = op_specs()
    aliases = sorted(a for spec in specs for a in spec.aliases)
    for spec in specs:
        op = spec.name
        params = {}
        for p in spec.params:
            params[p.name] = ({"type": "string", "enum": list(p.choices)} if p.choices is not None else
                              {"type": "number", "minimum": p.low, "maximum": p.high})
            params[p.name].update({"default": p.default, **({"description": p.help} if p.help else {})})
        names = [op, *spec.aliases]
        then: dict[str, Any] = {"properties": {"params": _obj(params)}}
        if spec.needs_tool:
            then["required"] = ["tool"]
        else:
            then["not"] = {"required": ["tool"]}
        rules.append(_when("op", names, then))
    props = {"op": {"type": "string", "enum": list(OPS) + aliases},
             "target": {"type": "string", "description": "the id of the object the op acts on"},
             "tool": {"type": "string", "description": "o2o ops: the id of the held object"},
             "region": {"type": "string", "description": "a part to grasp, e.g. handle"},
             "params": {"type": "object", "description": "the op's step parameters (docs/skills.md)"},
             "target_phrase": {"type": "string", "minLength": 1, "maxLength": 200,
                               "description": "the user's words for the target, grounded in the camera frame"},
             "tool_phrase": {"type": "string", "minLength": 1, "maxLength": 200,
                             "description": "the user's words for the held tool, grounded in the camera frame"}}
    assert list(props) == list(STEP_KEYS), "every step key has a schema"
    return _obj(props, ("op", "target"), allOf=rules)


def _predicate() -> dict[str, Any]:
    def arg(p: str, k: str) -> dict[str, Any]:
        if k == "what" and p == "fraction_inside":
            return {"type": "string", "pattern": r"^[a-z][a-z0-9_]*\.contents$", "description": "ID.contents",
                    "examples": ["cup.contents"]}
        if k in ("what", "support", "container", "on"):
            return {"type": "string", "description": "an object id"}
        if k == "direction":
            return {"oneOf": [{"type": "string", "enum": list(DIRECTION_WORDS)}, _vec3("a direction vector")]}
        return _num(PREDICATE_RANGES[k])

    rules = [_when("predicate", [p], _obj({"predicate": {}, **{k: arg(p, k) for k in req + opt}}, ("predicate",) + req))
             for p, (req, opt) in PREDICATES.items()]
    return {"type": "object", "required": ["predicate"],
            "properties": {"predicate": {"type": "string", "enum": list(PREDICATES)}}, "allOf": rules}


def _fault() -> dict[str, Any]:
    def arg(k: str) -> dict[str, Any]:
        if k == "what":
            return {"type": "string", "description": "an object id"}
        if k == "offset":
            return _vec3("how far the object is moved (m), at most 0.3 m long")
        return _num(FAULT_RANGES[k])

    rules = [_when("type", [t], _obj({"type": {}, **{k: arg(k) for k in req + opt}}, ("type",) + req))
             for t, (req, opt) in FAULT_KEYS.items()]
    return {"type": "object", "required": ["type"],
            "properties": {"type": {"type": "string", "enum": list(FAULT_KEYS)}}, "allOf": rules}


def scenario_schema() -> dict[str, Any]:
    """The JSON Schema of scenario YAML version 1 (module note)."""
    scene = _obj({"camera": _camera(), "light": _light(),
                  "objects": {"type": "array", "minItems": 1, "items": _object()},
                  "randomize": _obj({k: _num((*RANDOMIZE_RANGES[k], False, False), default=0.0)
                                     for k in RANDOMIZE_KEYS},
                                    description="per-seed jitter of the movable objects")},
                 ("objects",))
    assert list(scene["properties"]) == list(SCENE_KEYS)
    props: dict[str, Any] = {
        "version": {"type": "integer", "const": SCENARIO_VERSION},
        "name": {"type": "string", "pattern": NAME_RE.pattern, "examples": ["pour_water"]},
        "description": {"type": "string"},
        "seed": _int(0, SEED_MAX, default=0, description="default seed (the command line's --seed wins)"),
        "scene": scene,
        "instruction": {"type": "string", "minLength": 1, "description": "what to do, in words (planned)"},
        "steps": {"type": "array", "minItems": 1, "items": _step(), "description": "an explicit plan"},
        "success": {"type": "array", "minItems": 1, "items": _predicate()},
        "limits": _obj({"time_s": _num(TIME_RANGE_S, default=60.0, description="simulated seconds of the whole plan")}),
        "faults": {"type": "array", "items": _fault()},
    }
    assert list(props) == list(TOP_KEYS) and list(props["limits"]["properties"]) == list(LIMITS_KEYS)
    return {"$schema": SCHEMA_URL, "title": f"BridgeACT scenario, version {SCENARIO_VERSION}",
            "description": "Generated by `python -m bridgeact.runtime.scenario_schema` from the loader's tables "
                           "(docs/scenarios.md). The loader also checks what a schema cannot: ids naming scene "
                           "objects, reach, overlaps.",
            **_obj(props, TOP_REQUIRED, anyOf=[{"required": ["instruction"]}, {"required": ["steps"]}])}


def schema_text() -> str:
    return json.dumps(scenario_schema(), indent=2, ensure_ascii=False) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bridgeact.runtime.scenario_schema", description=__doc__.split("\n")[0])
    ap.add_argument("--write", metavar="PATH", help="write the schema here instead of printing it")
    a = ap.parse_args(argv)
    if a.write:
        from bridgeact.runtime.safe_io import atomic_write_text

        atomic_write_text(a.write, schema_text())
    else:
        sys.stdout.write(schema_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
