"""Scenario loader, part 2: `scene:` — the camera, the light, the objects and their randomisation.

A mixin of `runtime.scenario._Parser` (it uses the parser's `fail`, `soft`, `mapping`, `keys`, `number`,
`integer`, `vec3` and `text`). Each object's fields are checked independently, so one object with three
mistakes gives three paragraphs; an object with any mistake is left out of the scene, and references to
it elsewhere in the file are not reported again (`broken_ids`, `lenient_refs`).
"""
from __future__ import annotations

import math
import re
from typing import Any

from bridgeact.spec import (
    DEFAULT_FRICTION, FRUIT_SHAPES, NAMED_COLORS, TYPE_COLORS, TYPE_MASS, TYPE_SIZES, CameraSpec, LightSpec,
    ObjectSpec, RandomizeSpec,
)
from bridgeact.runtime.scenario_place import (
    FURNITURE_TYPES, OVERLAP_TOL_M, REACH_FURNITURE_M, REACH_MAX_M, REACH_MIN_M, REACH_Y_M, overlap_m, reach_problem,
)
from bridgeact.runtime.scenario_success import _show, _suggest
from bridgeact.spec.catalogue import CONTAINERS, nearest_color_name

SCENE_KEYS = ("camera", "light", "objects", "randomize")
LIGHT_KEYS = ("direction", "ambient", "diffuse")
LIGHT_RANGES = {"ambient": (0, 1, False, False), "diffuse": (0, 1, False, False)}
CAMERA_KEYS = ("position", "look_at", "width", "height", "fov_deg", "depth_noise_m", "near", "far")
OBJECT_KEYS = ("id", "type", "color", "position", "yaw_deg", "size", "contents", "joint", "shape", "mass", "friction")
OBJECT_REQUIRED = ("id", "type", "position")
RANDOMIZE_KEYS = ("position_jitter_m", "yaw_jitter_deg")
CONTAINER_TYPES = CONTAINERS  # cup, mug, bowl, basket, bottle
FIXED_TYPES = FURNITURE_TYPES + ("button", "hook")
# keys only some types take: key → the types
TYPE_ONLY_KEYS = {"contents": CONTAINER_TYPES, "joint": FURNITURE_TYPES, "shape": ("fruit",)}
TYPE_ALIASES = {"box": "block", "cube": "block", "glass": "cup", "apple": "fruit", "banana": "fruit",
                "door": "cabinet", "cupboard": "cabinet", "jar": "bottle", "dish": "plate"}
Z_RANGE_M = (-0.001, 0.5)
# key → (low, high, low_open, high_open)
CAMERA_RANGES = {"fov_deg": (10, 150, True, True), "depth_noise_m": (0, 0.1, False, False),
                 "near": (0, 1, True, False), "far": (0, 100, True, False)}
CAMERA_INT_RANGES = {"width": (32, 1920), "height": (32, 1920)}
RANDOMIZE_RANGES = {"position_jitter_m": (0, 0.1), "yaw_jitter_deg": (0, 180)}
# object key → (low, high, low_open, high_open)
OBJECT_RANGES = {"yaw_deg": (-360, 360, False, False), "mass": (0, 100, True, False),
                 "friction": (0, 5, True, False)}
SIZE_RANGE = (0, 2.0, True, False)
PARTICLES_RANGE = (1, 400)
JOINT_RANGE = (0, 1, False, False)
ID_RE = re.compile(r"^[a-z][a-z0-9_]*$")


class SceneChecks:
    """`scene:` → CameraSpec, ObjectSpecs, RandomizeSpec (module note)."""

    fail: Any
    soft: Any
    record: Any
    section: Any
    mapping: Any
    keys: Any
    number: Any
    integer: Any
    vec3: Any
    broken_ids: set[str]
    lenient_refs: bool
    written_ids: list[str]

    def camera(self, raw: Any) -> CameraSpec:
        key, c = "scene.camera", CameraSpec()
        d = self.mapping(raw, key, "camera: {position: [1.1, 0, 0.7], look_at: [0.5, 0, 0.05]}")
        with self.section() as sec:
            self.soft(self.keys, d, key, CAMERA_KEYS, "camera")
            pos = self.soft(self.vec3, d.get("position", c.position), f"{key}.position", c.position)
            look = self.soft(self.vec3, d.get("look_at", c.look_at), f"{key}.look_at", c.look_at)
            if pos is not None and look is not None and math.dist(pos, look) < 1e-3:
                self.record(self.fail(f"{key}.look_at", "is the camera position itself",
                                      "Point the camera at the table, e.g. look_at: [0.5, 0.0, 0.05]."))
            width, height = (self.soft(self.integer, d.get(k, getattr(c, k)), f"{key}.{k}", *CAMERA_INT_RANGES[k])
                             for k in ("width", "height"))
            fov, noise, near, far = (self.soft(self.number, d.get(k, getattr(c, k)), f"{key}.{k}", *CAMERA_RANGES[k])
                                     for k in ("fov_deg", "depth_noise_m", "near", "far"))
            if near is not None and far is not None and far <= near:
                self.record(self.fail(f"{key}.far", f"must be greater than near ({near:g}), got {far:g}",
                                      "Write e.g. far: 3.0."))
        if sec.failed:
            raise sec.error()
        return CameraSpec(pos, look, width, height, fov, noise, near, far)

    def light(self, raw: Any) -> LightSpec:
        key, dflt = "scene.light", LightSpec()
        d = self.mapping(raw, key, "light: {direction: [0.3, -0.4, 0.85]}")
        with self.section() as sec:
            self.soft(self.keys, d, key, LIGHT_KEYS, "light", ("direction",), {"direction": "direction: [0.3, -0.4, 0.85]"})
            v = self.soft(self.vec3, d.get("direction", dflt.direction), f"{key}.direction", (0.3, -0.4, 0.85))
            n = math.sqrt(sum(x * x for x in v)) if v is not None else 1.0
            if n < 1e-6:
                self.record(self.fail(f"{key}.direction", "must not be the zero vector (it points from the table "
                                      "toward the light)", "Write e.g. direction: [0.3, -0.4, 0.85]."))
            ambient, diffuse = (self.soft(self.number, d.get(k, getattr(dflt, k)), f"{key}.{k}", *LIGHT_RANGES[k])
                                for k in ("ambient", "diffuse"))
        if sec.failed:
            raise sec.error()
        return LightSpec((v[0] / n, v[1] / n, v[2] / n), ambient, diffuse)

    def randomize(self, raw: Any) -> RandomizeSpec:
        d = self.mapping(raw, "scene.randomize", "randomize: {position_jitter_m: 0.03, yaw_jitter_deg: 20}")
        with self.section() as sec:
            self.soft(self.keys, d, "scene.randomize", RANDOMIZE_KEYS, "randomize")
            values = [self.soft(self.number, d.get(k, 0.0), f"scene.randomize.{k}", *RANDOMIZE_RANGES[k])
                      for k in RANDOMIZE_KEYS]
        if sec.failed:
            raise sec.error()
        return RandomizeSpec(*values)

    # --- objects --------------------------------------------------------------
    def objects(self, raw: Any) -> list[ObjectSpec]:
        """The objects that are valid (each mistake recorded); raises only when `raw` is not a list."""
        if not isinstance(raw, list) or not raw:
            self.lenient_refs = True
            raise self.fail("scene.objects", f"must be a non-empty list of objects, got {_show(raw)}",
                            "Write e.g. objects: [{id: cup, type: cup, position: [0.5, 0.0, 0.0]}].")
        out: list[ObjectSpec] = []
        self.written_ids = [x["id"] for x in raw if isinstance(x, dict) and isinstance(x.get("id"), str)
                            and ID_RE.match(x["id"])]
        for i, item in enumerate(raw):
            o = self.soft(self.object, item, i)
            if o is None:
                oid = item.get("id") if isinstance(item, dict) else None
                if isinstance(oid, str) and ID_RE.match(oid):
                    self.broken_ids.add(oid)
                else:
                    self.lenient_refs = True  # what other keys call it cannot be known
                continue
            j = next((j for j, prev in enumerate(raw[:i]) if isinstance(prev, dict) and prev.get("id") == o.id), None)
            if j is not None:
                self.lenient_refs = True
                self.record(self.fail(f"scene.objects[{i}].id", f"`{o.id}` is already the id of scene.objects[{j}]",
                                      f"Give each object a unique id, e.g. {o.id}_2."))
                continue
            for prev in out:
                ov = overlap_m(o, o.position, prev, prev.position)
                if ov > OVERLAP_TOL_M:
                    gap = math.hypot(o.position[0] - prev.position[0], o.position[1] - prev.position[1])
                    j = next(k for k, r in enumerate(raw) if isinstance(r, dict) and r.get("id") == prev.id)
                    self.record(self.fail(
                        f"scene.objects[{i}].position",
                        f"`{o.id}` overlaps `{prev.id}` (scene.objects[{j}]): their centres are {gap:.3f} m apart "
                        f"but their footprints need {gap + ov:.3f} m",
                        f"Move one of them {ov - OVERLAP_TOL_M + 0.001:.3f} m or more further away; "
                        "stacked objects are not supported in v1."))
            out.append(o)
        return out

    def object(self, raw: Any, i: int) -> ObjectSpec:
        """One object mapping → ObjectSpec; every mistake in it is raised together (ScenarioErrors)."""
        key = f"scene.objects[{i}]"
        d = self.mapping(raw, key, "{id: cup, type: cup, position: [0.5, 0.0, 0.0]}")
        with self.section() as sec:
            self.soft(self.keys, d, key, OBJECT_KEYS, "object", OBJECT_REQUIRED,
                      {"id": "id: cup", "type": "type: cup", "position": "position: [0.5, 0.0, 0.0]"})
            oid = self.soft(self.object_id_text, d.get("id"), f"{key}.id") if "id" in d else None
            t = self.soft(self.object_type, d.get("type"), f"{key}.type") if "type" in d else None
            pos = self.soft(self.object_position, d.get("position"), f"{key}.position", oid or "the object", t) \
                if "position" in d else None
            yaw = self.soft(self.number, d.get("yaw_deg", 0.0), f"{key}.yaw_deg", *OBJECT_RANGES["yaw_deg"])
            color = self.soft(self.color, d.get("color", TYPE_COLORS.get(t or "", "red")), f"{key}.color")
            friction = self.soft(self.number, d.get("friction", DEFAULT_FRICTION), f"{key}.friction",
                                 *OBJECT_RANGES["friction"])
            if t is not None:
                size = self.soft(self.size, d.get("size", {}), f"{key}.size", t)
                mass = self.soft(self.number, d.get("mass", TYPE_MASS[t]), f"{key}.mass", *OBJECT_RANGES["mass"])
                extra = self.soft(self.type_only, d, key, t, oid or "the object")
        if sec.failed:
            raise sec.error()
        contents, joint, shape = extra
        return ObjectSpec(id=oid, type=t, position=pos, color=color[0], color_name=color[1], yaw_deg=yaw,
                          size=size, mass=mass, friction=friction, contents=contents, joint=joint, shape=shape,
                          fixed=t in FIXED_TYPES)

    def object_id_text(self, oid: Any, key: str) -> str:
        if not isinstance(oid, str) or not ID_RE.match(oid):
            fixed = re.sub(r"[^a-z0-9_]+", "_", oid.lower()[:40]).strip("_") if isinstance(oid, str) else ""
            fixed = fixed or "cup"
            raise self.fail(key, f"{_show(oid)} is not a valid id (lower-case letters, digits and `_`, "
                                 "starting with a letter)", f"Write e.g. id: {'o_' * (not fixed[0].isalpha())}{fixed}.")
        return oid

    def object_type(self, t: Any, key: str) -> str:
        if not isinstance(t, str) or t not in TYPE_SIZES:
            alias = TYPE_ALIASES.get(t.lower()) if isinstance(t, str) else None
            hint = f"Did you mean `{alias}`? " if alias else _suggest(t, list(TYPE_SIZES))
            raise self.fail(key, f"{_show(t)} is not an object type", f"{hint}Types: {', '.join(TYPE_SIZES)}.")
        return t

    def object_position(self, raw: Any, key: str, oid: str, t: str | None) -> tuple[float, float, float]:
        pos = self.vec3(raw, key, (0.5, 0.0, 0.0))
        if not Z_RANGE_M[0] <= pos[2] <= Z_RANGE_M[1]:
            raise self.fail(f"{key}[2]", f"z = {pos[2]:g} m is not in [{Z_RANGE_M[0]}, {Z_RANGE_M[1]}] m",
                            "z = 0 is the table top; write e.g. position: [%g, %g, 0.0]." % pos[:2])
        why = reach_problem(t, pos) if t is not None else None
        if why:
            far = REACH_FURNITURE_M if t in FURNITURE_TYPES else REACH_MAX_M
            raise self.fail(key, f"`{oid}` at {_show(pos)} is out of the arm's reach: it {why}",
                            f"Move it to an xy distance of {REACH_MIN_M}-{far} m from the origin with |y| <= "
                            f"{REACH_Y_M} m (best: x in [0.3, 0.8], y in [-0.35, 0.35]).")
        return pos

    def type_only(self, d: dict[Any, Any], key: str, t: str, oid: str) -> tuple[Any, Any, Any]:
        """(contents, joint, shape) of an object of type `t`."""
        for k, types in TYPE_ONLY_KEYS.items():
            if k in d and t not in types:
                raise self.fail(f"{key}.{k}", f"is only for type{'s' * (len(types) > 1)} {', '.join(types)}, and "
                                              f"`{oid}` is a {t}", f"Remove `{k}` from `{oid}`.")
        contents = joint = shape = None
        if "contents" in d:
            c = self.mapping(d["contents"], f"{key}.contents", "contents: {particles: 40}")
            self.keys(c, f"{key}.contents", ("particles",), "contents", ("particles",), {"particles": "particles: 40"})
            contents = {"particles": self.integer(c["particles"], f"{key}.contents.particles", *PARTICLES_RANGE)}
        if t in FURNITURE_TYPES:
            jd = self.mapping(d.get("joint", {}), f"{key}.joint", "joint: {start: 0.0}")
            self.keys(jd, f"{key}.joint", ("start",), "joint")
            joint = {"start": self.number(jd.get("start", 0.0), f"{key}.joint.start", *JOINT_RANGE)}
        if t == "fruit":
            shape = d.get("shape", FRUIT_SHAPES[0])
            if not isinstance(shape, str) or shape not in FRUIT_SHAPES:
                raise self.fail(f"{key}.shape", f"{_show(shape)} is not a fruit shape",
                                f"{_suggest(shape, FRUIT_SHAPES)}Write one of: {', '.join(FRUIT_SHAPES)}.")
        return contents, joint, shape

    def size(self, raw: Any, key: str, t: str) -> dict[str, float]:
        defaults = TYPE_SIZES[t]
        listing = ", ".join(f"{k} (default {v:g})" for k, v in defaults.items())
        d = self.mapping(raw, key, "size: {" + ", ".join(f"{k}: {v:g}" for k, v in defaults.items()) + "}")
        for k in d:
            if k not in defaults:
                raise self.fail(f"{key}.{_show(k) if not isinstance(k, str) else k[:40]}", f"is not a size key of a {t}",
                                f"{_suggest(k, list(defaults))}A {t} takes: {listing}.")
        size = {k: self.number(d.get(k, v), f"{key}.{k}", *SIZE_RANGE) for k, v in defaults.items()}
        if "wall" in size:
            dims = [size[k] for k in ("radius", "height", "z") if k in size]
            dims += [size[k] / 2 for k in ("x", "y") if k in size]
            if size["wall"] >= min(dims):
                raise self.fail(f"{key}.wall", f"wall thickness {size['wall']:g} m leaves no room inside the {t}",
                                f"Make it smaller than {min(dims):g} m.")
        return size

    def color(self, v: Any, key: str) -> tuple[tuple[float, float, float], str | None]:
        if isinstance(v, str):
            name = v.strip().lower()
            if name not in NAMED_COLORS:
                raise self.fail(key, f"`{v[:60]}` is not a colour name", f"{_suggest(name, list(NAMED_COLORS))}"
                                f"Write one of {', '.join(NAMED_COLORS)}, or [r, g, b] in 0..1.")
            return NAMED_COLORS[name], name
        if not isinstance(v, (list, tuple)) or len(v) != 3:
            raise self.fail(key, f"must be a colour name or [r, g, b], got {_show(v)}",
                            "Write e.g. color: red or color: [0.9, 0.1, 0.1].")
        rgb = [self.number(x, f"{key}[{i}]") for i, x in enumerate(v)]
        if any(not 0 <= x <= 1 for x in rgb):
            scaled = ", ".join(f"{min(max(x / 255, 0), 1):.2f}" for x in rgb)
            raise self.fail(key, f"components must be in 0..1, got {_show(v)}",
                            f"Write e.g. color: [{scaled}] (0-255 values divided by 255).")
        return (rgb[0], rgb[1], rgb[2]), nearest_color_name(rgb)
