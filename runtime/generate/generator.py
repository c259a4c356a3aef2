"""Generated scenes, op by op: draw a scene from its template, validate it with the scenario loader,
check the camera sees every object the task names (runtime/generate/view.py) and the arm can do it
(runtime/generate/reach.py), draw again until both hold.

Scene i of an op depends only on (seed, op, split, i) — its own numpy stream — so `--count 5`
writes the same first five files as `--count 50`, and the same arguments write the same bytes. The
reach check solves the candidates of all pending scenes of an op in one batch per round.
"""
from __future__ import annotations

import zlib
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from bridgeact.runtime.generate import ranges, reach, view
from bridgeact.runtime.generate.multi import multi
from bridgeact.runtime.generate.scene import Draft
from bridgeact.runtime.generate.templates import TEMPLATES
from bridgeact.runtime.generate.writer import dumps

OPS_ALL = tuple(TEMPLATES)  # the ten ops; `multi` composes them
GROUPS: dict[str, Callable[[np.random.Generator, str], Draft | None]] = {**TEMPLATES, "multi": multi}
MAX_DRAWS = 400  # draws per scene before the generator gives up (a template that cannot be satisfied)


class GenerateError(RuntimeError):
    pass


def parse_ops(text: str) -> list[str]:
    """`all` (the ten ops), `multi`, or a comma list of op names and/or `multi`; raises ValueError."""
    names = [t.strip() for t in str(text).split(",") if t.strip()]
    if not names:
        raise ValueError("is empty")
    out: list[str] = []
    for n in names:
        group = list(OPS_ALL) if n == "all" else [n]
        for g in group:
            if g not in GROUPS:
                raise ValueError(f"`{n}` is not an op")
            if g not in out:
                out.append(g)
    return out


def scene_rng(seed: int, group: str, split: str, i: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, zlib.crc32(group.encode()),
                                                         ranges.check_split(split), i]))


def scene_name(group: str, split: str, seed: int, i: int) -> str:
    return f"{group}_{split}_s{seed}_{i:04d}"


def _plain(v: Any) -> Any:
    """numpy scalars → Python numbers, recursively (safe_dump writes plain YAML only)."""
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


def to_yaml(doc: dict[str, Any]) -> str:
    return dumps(_plain(doc))


def _draw(group: str, rng: np.random.Generator, split: str, name: str, seed: int, i: int):
    """One candidate: (the document, the loaded Scenario, the plan the reach check follows)."""
    from bridgeact.runtime.scenario import parse_scenario

    fn = GROUPS[group]
    for _ in range(MAX_DRAWS):
        d = fn(rng, split)
        if d is None:
            continue
        doc = d.render(rng, name, f"Generated {group} scene ({split} split, seed {seed}, #{i}).")
        scn = parse_scenario(_plain(doc), file=f"{name}.yaml")  # a template that writes a bad scene is a bug here
        if view.out_of_view(scn, view.task_ids(d.steps, d.success)) is None:
            return doc, scn, d.steps
    raise GenerateError(f"the `{group}` template found no layout the camera sees in {MAX_DRAWS} draws")


@dataclass(frozen=True)
class Generated:
    file: str  # <name>.yaml
    text: str  # the YAML
    plan: list[dict[str, Any]]  # the steps the reach check followed (multi: the plan the planner should find)


def generate(groups: list[str], count: int, seed: int, split: str) -> list[Generated]:
    """`count` scenes of each group, in group then index order."""
    ranges.check_split(split)
    out: list[Generated] = []
    for group in groups:
        rngs = {i: scene_rng(seed, group, split, i) for i in range(count)}
        done: dict[int, tuple] = {}
        for _ in range(MAX_DRAWS):
            pending = [i for i in range(count) if i not in done]
            if not pending:
                break
            cands = {i: _draw(group, rngs[i], split, scene_name(group, split, seed, i), seed, i) for i in pending}
            verdict = reach.unreachable([(scn.objects, steps) for _, scn, steps in cands.values()])
            for i, why in zip(cands, verdict):
                if why is None:
                    done[i] = cands[i]
        else:
            raise GenerateError(f"`{group}`: {count - len(done)} scenes found no reachable layout")
        out += [Generated(f"{scene_name(group, split, seed, i)}.yaml", to_yaml(done[i][0]), done[i][2])
                for i in range(count)]
    return out
