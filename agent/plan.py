"""Plan validation and canonicalisation (docs/contracts.md §2).

A plan is data: a list of steps `{op, target, tool?, region?, params?, target_phrase?, tool_phrase?}`
(the phrases: the user's words naming each role's object, resolved by the grounder). It is
checked against the skill registry and the scene's objects, never executed as
code. `validate_steps` raises `PlanError` naming the key path (`steps[1].tool`)
and the fix; `canonicalize` inserts the grasps that docs/contracts.md §2 requires.
"""
from __future__ import annotations

import math
from typing import Any, Iterable, Sequence

from bridgeact.spec import ObjectSpec, Step
from bridgeact.spec.catalogue import HANDLE_TYPES
from bridgeact.skills.registry import OPS, canonical_op, op_spec

STEP_KEYS = ("op", "target", "tool", "region", "params", "target_phrase", "tool_phrase")
MAX_PHRASE_CHARS = 200


class PlanError(ValueError):
    """A plan that cannot be run: `key` is the path in the plan, `fix` what to write."""

    def __init__(self, key: str, problem: str, fix: str = "") -> None:
        self.key, self.problem, self.fix = key, problem, fix
        super().__init__(f"`{key}`: {problem}" + (f" {fix}" if fix else ""))


class PlanRefusal(PlanError):
    """The planner declines: the instruction names an object the scene lacks, is
    ambiguous, or asks for something no skill does. `reason` is one sentence."""

    def __init__(self, reason: str, key: str = "instruction") -> None:
        self.reason = reason
        super().__init__(key, reason)


class SafetyRefusal(PlanRefusal):
    """The instruction would act on a person or a body part (agent/safety.py)."""


def _ids(objects: Sequence[ObjectSpec]) -> dict[str, ObjectSpec]:
    return {o.id: o for o in objects}


def validate_step(raw: Any, i: int, objects: Sequence[ObjectSpec], key: str = "steps") -> Step:
    """One raw mapping → Step, or PlanError at `steps[i]...`."""
    where = f"{key}[{i}]"
    if not isinstance(raw, dict):
        raise PlanError(where, f"must be a mapping like {{op: grasp, target: cup}}, got {type(raw).__name__}")
    unknown = [k for k in raw if k not in STEP_KEYS]
    if unknown:
        raise PlanError(f"{where}.{unknown[0]}", "is not a step key.",
                        f"Use only {', '.join(STEP_KEYS)}.")
    op_raw = raw.get("op")
    if not isinstance(op_raw, str):
        raise PlanError(f"{where}.op", "is missing or not a string.", f"Write one of: {', '.join(OPS)}.")
    op = canonical_op(op_raw)
    if op is None:
        raise PlanError(f"{where}.op", f"`{op_raw}` is not a known operation.", f"Write one of: {', '.join(OPS)}.")
    spec = op_spec(op)
    by_id = _ids(objects)
    ids_hint = f"Scene ids: {', '.join(by_id) or '(none)'}."
    target = raw.get("target")
    if not isinstance(target, str) or not target:
        raise PlanError(f"{where}.target", "is missing or not an object id.", ids_hint)
    if target not in by_id:
        raise PlanError(f"{where}.target", f"`{target}` is not an object in the scene.", ids_hint)
    ttype = by_id[target].type
    if ttype not in spec.target_types:
        raise PlanError(f"{where}.target", f"`{op}` cannot act on `{target}` (a {ttype}).",
                        f"Its target must be one of: {', '.join(spec.target_types)}.")
    tool = raw.get("tool")
    if spec.needs_tool:
        if not isinstance(tool, str) or not tool:
            raise PlanError(f"{where}.tool", f"`{op}` needs the held object as `tool`.", ids_hint)
        if tool not in by_id:
            raise PlanError(f"{where}.tool", f"`{tool}` is not an object in the scene.", ids_hint)
        if tool == target:
            raise PlanError(f"{where}.tool", "tool and target must be different objects.")
        if by_id[tool].type not in spec.tool_types:
            raise PlanError(f"{where}.tool", f"`{op}` cannot use `{tool}` (a {by_id[tool].type}) as its tool.",
                            f"Its tool must be one of: {', '.join(spec.tool_types)}.")
    elif tool is not None:
        raise PlanError(f"{where}.tool", f"`{op}` is a single-object op: the gripper is the tool.",
                        "Remove `tool`.")
    region = raw.get("region")
    if region is not None and not isinstance(region, str):
        raise PlanError(f"{where}.region", "must be text such as \"door handle\".")
    params = raw.get("params") or {}
    if not isinstance(params, dict):
        raise PlanError(f"{where}.params", "must be a mapping of parameter names to values.")
    clean = dict(_checked_param(op, str(name), value, f"{where}.params.{name}") for name, value in params.items())
    phrases = {k: _checked_phrase(raw.get(k), f"{where}.{k}") for k in ("target_phrase", "tool_phrase")}
    if phrases["tool_phrase"] is not None and not spec.needs_tool:
        raise PlanError(f"{where}.tool_phrase", f"`{op}` has no tool to name.", "Remove `tool_phrase`.")
    return Step(op=op, target=target, tool=tool if spec.needs_tool else None, region=region, params=clean,
                **phrases)


def _checked_phrase(value: Any, key: str) -> str | None:
    """A role's phrase: None, or non-empty text of at most MAX_PHRASE_CHARS characters."""
    if value is None:
        return None
    if not isinstance(value, str) or not value.strip():
        raise PlanError(key, "must be the words naming the object, such as \"the red cup on the left\".")
    if len(value) > MAX_PHRASE_CHARS:
        raise PlanError(key, f"is {len(value)} characters long; at most {MAX_PHRASE_CHARS}.")
    return " ".join(value.split())


def default_phrase(obj: ObjectSpec) -> str:
    """What names an object when the instruction does not: "<colour> <type>" ("red cup")."""
    return f"{obj.color_name} {obj.type}" if obj.color_name else obj.type


def fill_phrases(steps: Sequence[Step], objects: Sequence[ObjectSpec]) -> list[Step]:
    """Every step with a phrase for each of its roles: the one it has, the phrase an earlier step gave
    the same object, or the object's `default_phrase`."""
    from dataclasses import replace

    by_id, known = _ids(objects), {}
    for s in steps:
        for oid, ph in ((s.target, s.target_phrase), (s.tool, s.tool_phrase)):
            if oid is not None and ph is not None:
                known.setdefault(oid, ph)
    out = []
    for s in steps:
        tp = s.target_phrase or known.get(s.target) or default_phrase(by_id[s.target])
        lp = None if s.tool is None else s.tool_phrase or known.get(s.tool) or default_phrase(by_id[s.tool])
        out.append(replace(s, target_phrase=tp, tool_phrase=lp))
    return out


def _checked_param(op: str, name: str, value: Any, key: str) -> tuple[str, Any]:
    """One step parameter checked against `op`'s registry entry → (name, value), or PlanError at `key`."""
    spec = op_spec(op)
    p = spec.param(name)
    if p is None:
        names = ", ".join(q.name for q in spec.params) or "none"
        raise PlanError(key, f"is not a parameter of `{op}`.", f"Parameters: {names}.")
    if p.type is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise PlanError(key, f"must be a finite number, got {value!r}.")
        value = float(value)
        if (p.low is not None and value < p.low) or (p.high is not None and value > p.high):
            raise PlanError(key, f"must be in [{p.low}, {p.high}], got {value}.")
    elif p.choices is not None and value not in p.choices:
        raise PlanError(key, f"must be one of {', '.join(p.choices)}, got {value!r}.")
    return p.name, value


def parse_param_overrides(texts: Sequence[str]) -> dict[str, dict[str, Any]]:
    """`--param OP.NAME=VALUE` texts → {op: {name: value}}, each checked as a plan's step parameter is."""
    out: dict[str, dict[str, Any]] = {}
    for text in texts:
        key, sep, raw = text.partition("=")
        op_raw, dot, name = key.strip().partition(".")
        where = f"--param {text}"
        if not (sep and dot and op_raw and name):
            raise PlanError(where, "must be OP.NAME=VALUE.", "For example: --param cut.aim=flow.")
        op = canonical_op(op_raw)
        if op is None:
            raise PlanError(where, f"`{op_raw}` is not a known operation.", f"Write one of: {', '.join(OPS)}.")
        value: Any = raw.strip()
        p = op_spec(op).param(name)
        if p is not None and p.type is float:
            try:
                value = float(value)
            except ValueError:
                pass  # reported as not a number below
        name, value = _checked_param(op, name, value, where)
        out.setdefault(op, {})[name] = value
    return out


def format_param_overrides(overrides: dict[str, dict[str, Any]]) -> list[str]:
    """The inverse of `parse_param_overrides`: ['cut.aim=flow', …], sorted."""
    return sorted(f"{op}.{name}={value:g}" if isinstance(value, float) else f"{op}.{name}={value}"
                  for op, ps in overrides.items() for name, value in ps.items())


def with_params(steps: Sequence[Step], overrides: dict[str, dict[str, Any]]) -> list[Step]:
    """Every step of an op in `overrides` with those parameters set (a run's `--param`)."""
    from dataclasses import replace

    return [replace(s, params={**s.params, **overrides[s.op]}) if s.op in overrides else s for s in steps]


def validate_steps(raw: Any, objects: Sequence[ObjectSpec], key: str = "steps") -> list[Step]:
    if not isinstance(raw, list) or not raw:
        raise PlanError(key, "must be a non-empty list of steps like [{op: grasp, target: cup}].")
    return [validate_step(r, i, objects, key) for i, r in enumerate(raw)]


def _grasp_for(oid: str, objects: Sequence[ObjectSpec], region: str | None, phrase: str | None = None) -> Step:
    obj = _ids(objects)[oid]
    if region is None and obj.type in HANDLE_TYPES:
        region = "handle"
    return Step(op="grasp", target=oid, region=region, target_phrase=phrase)


def canonicalize(steps: Iterable[Step], objects: Sequence[ObjectSpec]) -> list[Step]:
    """Insert missing grasps (docs/contracts.md §2) and drop redundant ones.

    Tracks what is in the gripper: `grasp X` holds X; ops with `releases`
    empty the hand. An op whose `holds` role is not in hand gets
    `grasp(target=<it>, region=handle for handle types)` before it.
    A grasp of what is already held is dropped.
    """
    out: list[Step] = []
    held: str | None = None
    for s in steps:
        spec = op_spec(s.op)
        if s.op == "grasp":
            if held == s.target:
                continue
            if s.region is None and _ids(objects)[s.target].type in HANDLE_TYPES:
                s = Step("grasp", s.target, None, "handle", dict(s.params), target_phrase=s.target_phrase)
            out.append(s)
            held = s.target
            continue
        need = s.tool if spec.holds == "tool" else s.target if spec.holds == "target" else None
        if need is not None and held != need:
            phrase = s.tool_phrase if spec.holds == "tool" else s.target_phrase
            out.append(_grasp_for(need, objects, None, phrase))  # region "handle" for handle types only
            held = need
        out.append(s)
        if spec.releases:
            held = None
    return out


def plan_to_dict(steps: Sequence[Step], instruction: str | None = None) -> dict[str, Any]:
    d: dict[str, Any] = {}
    if instruction is not None:
        d["instruction"] = instruction
    d["steps"] = [s.to_dict() for s in steps]
    return d
