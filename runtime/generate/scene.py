"""A generated scene while it is drafted: its objects, the ground it keeps free, the task.

`Draft.add` samples one object (size, colour, yaw, a free spot in reach on the split's cells);
`Draft.keep_free` reserves ground an op sweeps (a door's arc, a drawer's travel, a push's path);
`Draft.distractors` adds 0-4 other objects, some of a task object's type in another colour;
`Draft.render` resolves the instruction's `{id}` mentions ("the red cup" where another cup stands,
"the cup" or "the red cup" otherwise) and returns the scenario document (a dict, as the YAML has it).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bridgeact.runtime.generate import ranges
from bridgeact.runtime.scenario_place import reach_problem
from bridgeact.spec import footprint_radius

CLEARANCE_M = 0.015  # footprints at least this far apart (the loader allows 5 mm of overlap)
MOVABLE = ("block", "cup", "mug", "bowl", "plate", "basket", "bottle", "knife", "fruit")
FRUIT_SHAPES = ("apple", "orange", "banana")


@dataclass
class Obj:
    id: str
    type: str
    x: float
    y: float
    yaw: float
    size: dict[str, float]
    color: Any  # a colour name or [r, g, b]
    word: str  # its colour word (the name, or the nearest word to the rgb)
    shape: str | None = None
    joint: float | None = None
    particles: int | None = None

    @property
    def noun(self) -> str:
        return self.shape or self.type

    @property
    def radius(self) -> float:
        return footprint_radius(self.type, self.size)

    def to_yaml(self) -> dict[str, Any]:
        d: dict[str, Any] = {"id": self.id, "type": self.type}
        if self.shape:
            d["shape"] = self.shape
        d.update(color=self.color, position=[self.x, self.y, 0.0], yaw_deg=self.yaw, size=dict(self.size))
        if self.joint is not None:
            d["joint"] = {"start": self.joint}
        if self.particles is not None:
            d["contents"] = {"particles": self.particles}
        return d


@dataclass
class Draft:
    split: str
    objects: list[Obj] = field(default_factory=list)
    free_zones: list[tuple[float, float, float]] = field(default_factory=list)  # (x, y, radius) kept clear
    instruction: str = ""  # with {id} mentions
    steps: list[dict[str, Any]] = field(default_factory=list)  # the plan (written unless multi)
    success: list[dict[str, Any]] = field(default_factory=list)
    time_s: float = 60.0
    camera: tuple[tuple[float, float, float], tuple[float, float, float]] = ((1.1, 0.0, 0.7), (0.5, 0.0, 0.05))
    write_steps: bool = True

    def by_id(self, oid: str) -> Obj:
        return next(o for o in self.objects if o.id == oid)

    # --- placement ------------------------------------------------------------------------------
    def is_free(self, x: float, y: float, r: float, type_: str, ignore: tuple[str, ...] = ()) -> bool:
        if reach_problem(type_, (x, y, 0.0)) is not None:
            return False
        for o in self.objects:
            if o.id not in ignore and math.hypot(x - o.x, y - o.y) < r + o.radius + CLEARANCE_M:
                return False
        return all(math.hypot(x - zx, y - zy) >= r + zr for zx, zy, zr in self.free_zones)

    def keep_free(self, pts: list[tuple[float, float]], r: float) -> None:
        self.free_zones += [(float(x), float(y), float(r)) for x, y in pts]

    def new_id(self, base: str) -> str:
        ids = {o.id for o in self.objects}
        if base not in ids:
            return base
        k = 2
        while f"{base}_{k}" in ids:
            k += 1
        return f"{base}_{k}"

    def add(self, rng: np.random.Generator, type_: str, reach: dict | None = None, shape: str | None = None,
            size: dict[str, float] | None = None, at: tuple[float, float] | None = None, yaw: float | None = None,
            tries: int = 40, **extra: Any) -> Obj | None:
        """Sample one object and place it on a free spot (None when none is found)."""
        if type_ == "fruit" and shape is None:
            shape = FRUIT_SHAPES[int(rng.integers(3))]
        size = size or ranges.size(rng, type_, self.split)
        avoid = tuple(o.word for o in self.objects if o.noun == (shape or type_))
        drawn = ranges.color(rng, self.split, shape=shape, avoid=avoid)
        if drawn is None:
            return None
        color, word = drawn
        o = Obj(self.new_id(shape or type_), type_, 0.0, 0.0, 0.0, size, color, word, shape=shape, **extra)
        for _ in range(tries if at is None else 1):
            xy = at or ranges.position(rng, reach or ranges.MOVABLE_REACH, self.split)
            if xy is None or not self.is_free(xy[0], xy[1], o.radius, type_):
                continue
            o.x, o.y = float(xy[0]), float(xy[1])
            if yaw is not None:
                o.yaw = yaw
            elif type_ in ranges.FURNITURE or type_ == "hook":
                o.yaw = ranges.facing_yaw(rng, o.x, o.y, self.split)
            else:
                o.yaw = ranges.movable_yaw(rng, self.split)
            self.objects.append(o)
            return o
        return None

    def distractors(self, rng: np.random.Generator, n_max: int = 4) -> None:
        """0..n_max other movable objects; each is, with probability 0.4, of a task object's type (one the
        instruction names: it then says which by colour); none shares a noun with an unnamed task object."""
        named = [o for o in self.objects if "{%s}" % o.id in self.instruction]
        unnamed = {o.noun for o in self.objects if o not in named}
        task_types = [(o.type, o.shape) for o in named if o.type in MOVABLE]
        for _ in range(int(rng.integers(0, n_max + 1))):
            if task_types and rng.random() < 0.4:
                t, shape = task_types[int(rng.integers(len(task_types)))]
            else:
                t, shape = MOVABLE[int(rng.integers(len(MOVABLE)))], None
                if t == "fruit":
                    shape = FRUIT_SHAPES[int(rng.integers(3))]
            if (shape or t) not in unnamed:
                self.add(rng, t, shape=shape, tries=12)

    # --- the document ---------------------------------------------------------------------------
    def mention(self, rng: np.random.Generator, oid: str) -> str:
        o = self.by_id(oid)
        same = [q for q in self.objects if q.noun == o.noun]
        return f"{o.word} {o.noun}" if len(same) > 1 or rng.random() < 0.5 else o.noun

    def render(self, rng: np.random.Generator, name: str, description: str) -> dict[str, Any]:
        words = {o.id: self.mention(rng, o.id) for o in self.objects}
        instruction = self.instruction.format(**words)
        instruction = instruction[0].upper() + instruction[1:]
        eye, look = self.camera
        cam = ranges.camera(rng, eye, look)
        doc: dict[str, Any] = {
            "version": 1, "name": name, "description": description, "seed": 0,
            "scene": {"camera": cam, "light": {"direction": ranges.light(rng, self.split),
                                                "ambient": round(float(rng.uniform(0.45, 0.75)), 3),
                                                "diffuse": round(float(rng.uniform(0.25, 0.5)), 3)},
                      "objects": [o.to_yaml() for o in self.objects]},
            "instruction": instruction}
        if self.write_steps:
            doc["steps"] = [dict(s) for s in self.steps]
        doc["success"] = [dict(s) for s in self.success]
        doc["limits"] = {"time_s": self.time_s}
        return doc


def local_to_world(o: Obj, lx: float, ly: float) -> tuple[float, float]:
    """A point of the object's local frame (x forward of its front is −x) → world xy."""
    c, s = math.cos(math.radians(o.yaw)), math.sin(math.radians(o.yaw))
    return o.x + c * lx - s * ly, o.y + s * lx + c * ly


def front_zone(o: Obj, depth: float, step: float = 0.07) -> list[tuple[float, float]]:
    """Points covering the ground in front of a fixed object's front face (local −x) to `depth`."""
    X, Y = o.size.get("x", 0.1), o.size.get("y", 0.1)
    pts = []
    for lx in np.arange(-X / 2 - step / 2, -X / 2 - depth - 1e-9, -step):
        for ly in np.linspace(-Y / 2, Y / 2, max(2, int(math.ceil(Y / step)) + 1)):
            pts.append(local_to_world(o, float(lx), float(ly)))
    return pts


def path_zone(x0: float, y0: float, x1: float, y1: float, step: float = 0.03) -> list[tuple[float, float]]:
    n = max(1, int(math.ceil(math.hypot(x1 - x0, y1 - y0) / step)))
    return [(x0 + (x1 - x0) * k / n, y0 + (y1 - y0) * k / n) for k in range(n + 1)]
