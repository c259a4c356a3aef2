"""Scenario YAML loader and validator (docs/contracts.md §1; reference: docs/scenarios.md, schema:
docs/scenario.schema.json).

`load_scenario(path)` reads a regular file of at most 256 KiB, bounds its nesting and alias expansion
and loads it with a SafeLoader only (tags such as `!!python/object` are rejected, nothing is executed;
runtime/scenario_yaml.py), validates every key and returns a `bridgeact.spec.Scenario` with all
defaults filled. Every problem in the file is reported at once: `ScenarioError` is one paragraph
naming the file, the key path and what to write instead; `ScenarioErrors` (a ScenarioError) holds
several, one paragraph each. The returned scenario is NOT randomised: the caller applies
`apply_randomization(scn, seed)` per run (seed from `--seed` or `scn.seed`).
"""
from __future__ import annotations

import math
import re
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator, Sequence

from bridgeact.agent.plan import PlanError, validate_step
from bridgeact.spec import SCENARIO_VERSION, Scenario, Step
from bridgeact.runtime.scenario_objects import (  # noqa: F401 - the scene tables, re-exported
    CAMERA_KEYS, CAMERA_RANGES, CONTAINER_TYPES, FIXED_TYPES, ID_RE, OBJECT_KEYS, RANDOMIZE_KEYS, SCENE_KEYS,
    TYPE_ALIASES, Z_RANGE_M, SceneChecks,
)
from bridgeact.runtime.scenario_place import (  # noqa: F401 - the placement rules, re-exported
    FURNITURE_TYPES, MAX_TRIES, OVERLAP_TOL_M, REACH_FURNITURE_M, REACH_MAX_M, REACH_MIN_M, REACH_Y_M,
    apply_randomization, overlap_m, reach_problem,
)
from bridgeact.runtime.scenario_success import _show, _suggest, SuccessChecks
from bridgeact.runtime.scenario_yaml import MAX_BYTES, MAX_DEPTH, MAX_EXPANDED, parse_text, read_text  # noqa: F401

TOP_KEYS = ("version", "name", "description", "seed", "scene", "instruction", "steps", "success", "limits",
            "faults")
TOP_REQUIRED = ("version", "name", "scene")
LIMITS_KEYS = ("time_s",)
TIME_RANGE_S = (0, 3600, True, False)
SEED_MAX = 2**32 - 1  # numpy, pybullet and torch all take a 32-bit seed
NAME_RE = re.compile(r"^[A-Za-z0-9_.-]+$")
_NUMBER_TEXT = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


class ScenarioError(ValueError):
    """A scenario that cannot be used: `file`, `key` (path like `scene.objects[2].position`),
    `problem` (what is wrong) and `fix` (what to write instead)."""

    def __init__(self, file: str, key: str, problem: str, fix: str = "") -> None:
        self.file, self.key, self.problem, self.fix = str(file), key, problem, fix
        text = f"{self.file}: " + (f"{key}: " if key else "") + problem.rstrip(" .") + "."
        if fix.strip():
            text += " " + fix.strip() + ("" if fix.strip()[-1] in ".?!" else ".")
        super().__init__(" ".join(text.split()))

    @property
    def errors(self) -> list["ScenarioError"]:
        return [self]

    def __reduce__(self) -> tuple[Any, ...]:  # picklable across worker processes
        return (type(self), (self.file, self.key, self.problem, self.fix))


class ScenarioErrors(ScenarioError):
    """Several problems in one file: str() is one paragraph per problem (a blank line between them);
    `file`, `key`, `problem` and `fix` are the first one's."""

    def __init__(self, errors: Sequence[ScenarioError]) -> None:
        self._errors = [x for e in errors for x in e.errors]
        first = self._errors[0]
        super().__init__(first.file, first.key, first.problem, first.fix)
        self.args = ("\n\n".join(str(e) for e in self._errors),)

    def __str__(self) -> str:
        return self.args[0]

    @property
    def errors(self) -> list[ScenarioError]:
        return list(self._errors)

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self._errors,))


def raise_all(errors: Sequence[ScenarioError]) -> None:
    """Raise nothing, the one error, or ScenarioErrors for several."""
    if len(errors) == 1:
        raise errors[0]
    if errors:
        raise ScenarioErrors(errors)


class _Quiet(ScenarioError):
    """A reference to an object whose own entry was already reported: not reported again."""

    def __init__(self) -> None:
        super().__init__("", "", "refers to an object reported above")


class _Section:
    def __init__(self) -> None:
        self.errors: list[ScenarioError] = []

    @property
    def failed(self) -> bool:
        return bool(self.errors)

    def error(self) -> ScenarioError:
        return self.errors[0] if len(self.errors) == 1 else ScenarioErrors(self.errors)


def _join(key: str, sub: str) -> str:
    return f"{key}.{sub}" if key else sub


def _key_text(k: Any) -> str:
    return k[:60] if isinstance(k, str) else _show(k)


def _interval(lo: float, hi: float, lo_open: bool, hi_open: bool) -> str:
    return f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"


class _Parser(SceneChecks, SuccessChecks):
    """Validates one parsed YAML document, recording every problem (`soft`, `record`, `section`)."""

    def __init__(self, file: str) -> None:
        self.file = file
        self._sinks: list[list[ScenarioError]] = [[]]
        self.broken_ids: set[str] = set()  # objects reported as wrong: references to them are not re-reported
        self.lenient_refs = False  # an object without a usable id: no reference can be checked
        self.written_ids: list[str] = []  # every well-formed id in scene.objects, for hints

    def fail(self, key: str, problem: str, fix: str = "") -> ScenarioError:
        return ScenarioError(self.file, key, problem, fix)

    @staticmethod
    def quiet() -> ScenarioError:
        """The error for a reference already reported through its object (recorded as nothing)."""
        return _Quiet()

    def record(self, e: ScenarioError) -> None:
        if not isinstance(e, _Quiet):
            self._sinks[-1].extend(e.errors)

    def soft(self, fn: Any, *args: Any, **kw: Any) -> Any:
        """fn(*args) or None, its ScenarioError(s) recorded instead of raised."""
        try:
            return fn(*args, **kw)
        except ScenarioError as e:
            self.record(e)
            return None

    @contextmanager
    def section(self) -> Iterator[_Section]:
        """Collect what `soft`/`record` catch inside into the section (raise it as one with sec.error())."""
        sec = _Section()
        self._sinks.append(sec.errors)
        try:
            yield sec
        finally:
            self._sinks.pop()

    # --- primitive checks ---------------------------------------------------
    def mapping(self, v: Any, key: str, example: str) -> dict[Any, Any]:
        if not isinstance(v, dict):
            raise self.fail(key, f"must be a mapping, got {type(v).__name__} {_show(v)}", f"Write e.g. {example}.")
        return v

    def keys(self, d: dict[Any, Any], key: str, allowed: Sequence[str], what: str,
             required: Sequence[str] = (), hints: dict[str, str] | None = None) -> None:
        """Every unknown and every missing key of `d`, raised together."""
        errors = [self.fail(_join(key, _key_text(k)), f"is not a known {what} key",
                            f"{_suggest(k, allowed)}Allowed keys: {', '.join(allowed)}.") for k in d if k not in allowed]
        for k in required:
            if k not in d:
                hint = (hints or {}).get(k, "")
                errors.append(self.fail(_join(key, k), "is missing", f"Add it{', e.g. ' + hint if hint else ''}."))
        raise_all(errors)

    def number(self, v: Any, key: str, lo: float = -math.inf, hi: float = math.inf,
               lo_open: bool = False, hi_open: bool = False) -> float:
        write = "Write a plain number" if key.endswith("]") else f"Write {key.rsplit('.', 1)[-1]}:"
        if isinstance(v, str) and len(v) < 40 and _NUMBER_TEXT.match(v.strip()):
            raise self.fail(key, f"`{v}` is read as text, not a number (YAML needs a decimal point in "
                                 "exponent notation)", f"{write} {float(v)!r}.")
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.fail(key, f"must be a number, got {type(v).__name__} {_show(v)}",
                            f"{write} followed by a number such as 0.5" + (" (true/false are not numbers)"
                                                                            if isinstance(v, bool) else ""))
        if isinstance(v, int) and abs(v) > 1e15:
            raise self.fail(key, f"must be a plain number, got {_show(v)}", "Write a value in range.")
        if not math.isfinite(v):
            raise self.fail(key, f"must be a finite number, got {v}", "Write a plain number instead of .nan or .inf.")
        if (v <= lo if lo_open else v < lo) or (v >= hi if hi_open else v > hi):
            raise self.fail(key, f"must be in {_interval(lo, hi, lo_open, hi_open)}, got {v:g}",
                            "Write a value in that range.")
        return float(v)

    def integer(self, v: Any, key: str, lo: int, hi: int | None = None) -> int:
        if isinstance(v, bool) or not isinstance(v, int):
            ex = int(v) if isinstance(v, float) and v.is_integer() and abs(v) < 1e15 else lo
            raise self.fail(key, f"must be a whole number, got {type(v).__name__} {_show(v)}",
                            f"Write e.g. {key.rsplit('.', 1)[-1]}: {ex}.")
        if v < lo or (hi is not None and v > hi):
            rng = f"in [{lo}, {hi}]" if hi is not None else f"{lo} or more"
            raise self.fail(key, f"must be {rng}, got {_show(v)}", "Write a whole number in that range.")
        return v

    def vec3(self, v: Any, key: str, example: Sequence[float]) -> tuple[float, float, float]:
        name = key.rsplit(".", 1)[-1]
        if not isinstance(v, (list, tuple)) or len(v) != 3:
            if isinstance(v, (list, tuple)) and len(v) < 3 and all(
                    isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and abs(x) < 1e6
                    for x in v):
                example = (list(v) + [0.0, 0.0, 0.0])[:3]
            ex = ", ".join(f"{float(x):g}" if float(x) != int(x) else f"{float(x):.1f}" for x in example)
            raise self.fail(key, f"must be a list of 3 numbers [x, y, z] in metres, got {_show(v)}",
                            f"Write e.g. {name}: [{ex}].")
        with self.section() as sec:
            xyz = [self.soft(self.number, x, f"{key}[{i}]") for i, x in enumerate(v)]
        if sec.failed:
            raise sec.error()
        return tuple(xyz)  # type: ignore[return-value]

    def text(self, v: Any, key: str, example: str) -> str:
        if not isinstance(v, str) or not v.strip():
            raise self.fail(key, f"must be non-empty text, got {type(v).__name__} {_show(v)}",
                            f"Write e.g. {key.rsplit('.', 1)[-1]}: {example}.")
        return v.strip()

    def object_id(self, v: Any, key: str, by_id: dict[str, Any]) -> str:
        if isinstance(v, str) and v in by_id:
            return v
        if self.lenient_refs or (isinstance(v, str) and v in self.broken_ids):
            raise self.quiet()
        shown = f"`{v[:60]}`" if isinstance(v, str) else _show(v)
        ids = self.written_ids or list(by_id)
        raise self.fail(key, f"{shown} is not an object in the scene", _suggest(v, ids) + f"Scene ids: {', '.join(ids)}.")

    # --- document -------------------------------------------------------------
    def scenario(self, data: Any) -> Scenario:
        if data is None:
            raise self.fail("", "the file is empty", "Write a mapping starting with `version: 1` and `name:`.")
        if not isinstance(data, dict):
            raise self.fail("", f"the document must be a mapping of keys (version, name, scene, ...), "
                                f"got a {type(data).__name__}", "Start the file with `version: 1`.")
        if "version" not in data:
            raise self.fail("version", "is missing", "Add it, e.g. version: 1.")
        version = data["version"]
        if type(version) is not int or version != SCENARIO_VERSION:
            raise self.fail("version", f"{_show(version)} is not a supported version",
                            f"Write version: {SCENARIO_VERSION} (the only version this runtime reads).")
        self.soft(self.keys, data, "", TOP_KEYS, "top-level", TOP_REQUIRED,
                  {"name": "name: pour_water", "scene": "scene: {objects: [...]}"})
        name = self.soft(self.name, data["name"]) if "name" in data else None
        description = self.soft(self.description, data.get("description", ""))
        seed = self.soft(self.integer, data.get("seed", 0), "seed", 0, SEED_MAX)
        camera, light, objects, randomize = self.scene(data)
        instruction = steps = None
        if "instruction" in data:
            instruction = self.soft(self.text, data["instruction"], "instruction", "Pick up the red cup")
        if "steps" in data:
            steps = self.soft(self.steps, data["steps"], objects)
        elif instruction is None and "instruction" not in data:
            self.record(self.fail("instruction", "is missing, and there are no `steps` either",
                                  "Add instruction: <what the robot should do>, or an explicit steps: list."))
        success = self.soft(self.success, data["success"], objects) if "success" in data else []
        time_s = self.soft(self.limits, data.get("limits", {}))
        from bridgeact.runtime.faults import parse_faults

        faults = self.soft(parse_faults, self, data["faults"], [o.id for o in objects]) if "faults" in data else []
        raise_all(self._sinks[0])
        return Scenario(name=name, objects=objects, version=SCENARIO_VERSION, description=description,
                        seed=seed, camera=camera, light=light, randomize=randomize, instruction=instruction,
                        steps=steps, success=success, time_s=time_s, faults=faults, path=self.file)

    def name(self, v: Any) -> str:
        name = self.text(v, "name", "pour_water")
        if not NAME_RE.match(name):
            fixed = re.sub(r"[^A-Za-z0-9_.-]+", "_", name[:60]).strip("_") or "my_task"
            raise self.fail("name", f"`{name[:60]}` may only contain letters, digits, `_`, `.` and `-`",
                            f"Write e.g. name: {fixed}.")
        return name

    def description(self, v: Any) -> str:
        if not isinstance(v, str):
            raise self.fail("description", f"must be text, got {type(v).__name__}", "Quote it: description: \"...\".")
        return v.strip()

    def scene(self, data: dict[Any, Any]) -> tuple[Any, list[Any], Any]:
        """(camera, light, objects, randomize); the objects that are valid (an empty list when `scene` is
        unusable); light None when the scene has none."""
        if "scene" not in data:
            self.lenient_refs = True
            return None, None, [], None
        scene = self.soft(self.mapping, data["scene"], "scene",
                          "scene: {objects: [{id: cup, type: cup, position: [0.5, 0, 0]}]}")
        if scene is None:
            self.lenient_refs = True
            return None, None, [], None
        self.soft(self.keys, scene, "scene", SCENE_KEYS, "scene", ("objects",), {"objects": "objects: [{id: cup, ...}]"})
        camera = self.soft(self.camera, scene.get("camera", {}))
        light = self.soft(self.light, scene["light"]) if "light" in scene else None
        objects = self.soft(self.objects, scene["objects"]) if "objects" in scene else None
        if objects is None:
            self.lenient_refs = True
        randomize = self.soft(self.randomize, scene.get("randomize", {}))
        return camera, light, objects or [], randomize

    def steps(self, raw: Any, objects: list[Any]) -> list[Step]:
        """Every step checked; a step naming an object already reported is not reported again."""
        if not isinstance(raw, list) or not raw:
            raise self.fail("steps", "must be a non-empty list of steps like [{op: grasp, target: cup}]")
        out: list[Step] = []
        with self.section() as sec:
            for i, item in enumerate(raw):
                try:
                    out.append(validate_step(item, i, objects, key="steps"))
                except PlanError as e:
                    role = e.key.rsplit(".", 1)[-1]
                    named = item.get(role) if isinstance(item, dict) and role in ("target", "tool") else None
                    if named is not None and "not an object in the scene" in e.problem and (
                            self.lenient_refs or named in self.broken_ids):
                        continue
                    fix = e.fix
                    if "not an object in the scene" in e.problem and self.written_ids:
                        fix = _suggest(named, self.written_ids) + f"Scene ids: {', '.join(self.written_ids)}."
                    self.record(self.fail(e.key, e.problem, fix))
        if sec.failed:
            raise sec.error()
        return out

    def limits(self, raw: Any) -> float:
        limits = self.mapping(raw, "limits", "limits: {time_s: 60}")
        with self.section() as sec:
            self.soft(self.keys, limits, "limits", LIMITS_KEYS, "limits")
            time_s = self.soft(self.number, limits.get("time_s", 60.0), "limits.time_s", *TIME_RANGE_S)
        if sec.failed:
            raise sec.error()
        return time_s


def load_scenario_text(text: str, file: str = "<string>") -> Scenario:
    """Parse and validate scenario YAML text (bounded, safe_load only)."""
    return _Parser(file).scenario(parse_text(text, lambda k, p, f="": ScenarioError(file, k, p, f)))


def parse_scenario(data: Any, file: str = "<string>") -> Scenario:
    """Validate an already-parsed document (dicts, lists, scalars) into a Scenario."""
    return _Parser(file).scenario(data)


def check_seed(seed: Any, file: str, key: str = "--seed") -> None:
    """ScenarioError unless `seed` is a whole number in [0, 2**32 - 1]."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= SEED_MAX:
        raise ScenarioError(file, key, f"must be a whole number in [0, {SEED_MAX}], got {_show(seed)}",
                            "Pass e.g. --seed 0.")


def load_scenario(path: str | Path, seed: int | None = None) -> Scenario:
    """Read, validate and return the un-randomised scenario; `seed` (e.g. --seed) overrides the file's."""
    file = str(path)
    if seed is not None:
        check_seed(seed, file)
    text = read_text(path, lambda k, p, f="": ScenarioError(file, k, p, f))
    scn = load_scenario_text(text, file)
    scn.path = file
    if seed is not None:
        scn.seed = seed
    return scn
