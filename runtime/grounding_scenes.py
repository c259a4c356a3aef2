"""Grounding scenes: shipped scenarios with new layouts, extra distractors and new colours, rendered once.

A scene is one scenario YAML (picked from a directory) with every object recoloured (most of them)
and 1-4 distractors added (half the time one of a type already there, a third of those in the same
colour word — the ambiguous and relational cases), positions re-drawn by the scenario's
randomisation, the camera moved by a few centimetres, sometimes depth noise and one object lifted
as if held. Colours are named per split: the train split names them with
`phrases.TRAIN_COLOUR_WORDS`, the test split with `phrases.TEST_COLOUR_WORDS` (never seen in
training); a colour is either a word's lexicon colour jittered in Lab or a random RGB, and is named
by the nearest word of the split's set. `--twins SHARE` makes that share of scenes start their
distractors with a scaled twin (a movable object's type and colour word at 0.6–0.72× or 1.3–1.45×
its size) — more of the lookalikes that ambiguity and relations turn on; 0 (the default) leaves
the scenes as they are.

Each frame carries the simulator's labels (seg, labels) and the objects' truth (`SceneObject`s) —
for training and evaluation only; nothing at run time reads these files.

    python -m bridgeact.runtime.grounding_scenes --scenarios scenarios --split train --count 2000 \\
        --seed 1000 --out /tmp/frames
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import yaml

from bridgeact.grounding.base import Observation
from bridgeact.grounding.learned.frames import save_frame
from bridgeact.grounding.learned.phrases import TEST_COLOUR_WORDS, TRAIN_COLOUR_WORDS, SceneObject
from bridgeact.grounding.lexicon import colour_lexicon, nearest_colour_word
from bridgeact.spec import FRUIT_SHAPES, TYPE_SIZES, ObjectSpec

DISTRACTOR_TYPES = ("block", "cup", "mug", "bowl", "plate", "bottle", "fruit", "knife", "basket", "button")
MOVABLE = ("block", "cup", "mug", "bowl", "plate", "bottle", "fruit", "knife", "basket")
SPLITS = {"train": 0, "test": 1}


def scenario_files(where: str | Path) -> list[Path]:
    """The scenario YAMLs of a directory (not its sub-directories), or one file."""
    p = Path(where)
    files = sorted(p.glob("*.yaml")) if p.is_dir() else [p]
    if not files:
        raise FileNotFoundError(f"no scenario YAMLs in {p}")
    return files


def _colour(rng: np.random.Generator, words: tuple[str, ...]) -> tuple[list[float], str]:
    """A colour (RGB 0..1) and the nearest word of `words` naming it."""
    lex = colour_lexicon()
    if rng.random() < 0.3:
        rgb = rng.uniform(0.05, 0.95, 3)
    else:
        base = np.asarray(lex[words[int(rng.integers(len(words)))]])
        rgb = np.clip(base + rng.normal(0, 0.05, 3), 0.02, 0.98)
    return [round(float(x), 3) for x in rgb], nearest_colour_word(rgb, words)


def _size(t: str, scale: float) -> dict[str, float]:
    return {k: (v if k == "wall" else round(v * scale, 4)) for k, v in TYPE_SIZES[t].items()}


def _volume(t: str, s: dict[str, float]) -> float:
    if t == "knife":
        return s["length"] * s["blade_height"] * 0.02
    if t == "fruit":
        return s["radius"] ** 3 * 4.19
    if "radius" in s:
        return math.pi * s["radius"] ** 2 * s.get("height", 2 * s["radius"])
    if t == "hook":
        return s["height"] * s["peg_length"] * 0.05
    return s.get("x", 0.05) * s.get("y", 0.05) * s.get("z", 0.05)


def _free_spot(rng: np.random.Generator, t: str, size: dict[str, float], placed: list[ObjectSpec]
               ) -> tuple[float, float, float] | None:
    from bridgeact.runtime.scenario_place import overlap_m, reach_problem

    probe = ObjectSpec("probe", t, (0, 0, 0), (0, 0, 0), size=size)
    for _ in range(60):
        pos = (float(rng.uniform(0.3, 0.78)), float(rng.uniform(-0.4, 0.4)), 0.0)
        if reach_problem(t, pos) is None and all(overlap_m(probe, pos, q, q.position) < -0.01 for q in placed):
            return pos
    return None


def sample_scenario(path: Path, split: str, seed: int, twins: float = 0.0) -> tuple[Any, dict[str, str]]:
    """A randomised scenario from `path` → (Scenario, {object id: colour word}). `twins` in [0, 1]:
    the share of scenes whose first distractor is a scaled twin — a movable object's type and colour
    word, 0.6–0.72× or 1.3–1.45× its size (drawn from a stream of its own, so `twins=0` gives the
    default scenes bit for bit)."""
    from bridgeact.runtime.scenario import apply_randomization, parse_scenario

    if not 0.0 <= twins <= 1.0:
        raise ValueError(f"`twins` must be in [0, 1], got {twins}")
    rng = np.random.default_rng([SPLITS[split], seed, 7])
    twin_rng = np.random.default_rng([SPLITS[split], seed, 13])
    words = TRAIN_COLOUR_WORDS if split == "train" else TEST_COLOUR_WORDS
    data = yaml.safe_load(path.read_text())
    data.pop("success", None)  # a grounding scene has no task to check (and YAML 1.1 reads `on:` as True)
    base = parse_scenario(data, str(path))
    raw = data["scene"]["objects"]
    names: dict[str, str] = {}
    for o, spec in zip(raw, base.objects):
        if rng.random() < 0.3 and spec.color_name:
            names[o["id"]] = "gray" if spec.color_name == "grey" else spec.color_name
        else:
            o["color"], names[o["id"]] = _colour(rng, words)
    placed = list(base.objects)
    twin = twins > 0 and twin_rng.random() < twins and [o for o in placed if o.type in MOVABLE and o.id in names]
    for k in range(int(rng.integers(1, 5))):
        if twin and k == 0:
            src = twin[int(twin_rng.integers(len(twin)))]
            t = src.type
            scale = float(twin_rng.uniform(0.6, 0.72) if twin_rng.random() < 0.5 else twin_rng.uniform(1.3, 1.45))
        else:
            same = rng.random() < 0.5 and [o for o in placed if o.type in MOVABLE]
            src = same[int(rng.integers(len(same)))] if same else None
            t = src.type if src else DISTRACTOR_TYPES[int(rng.integers(len(DISTRACTOR_TYPES)))]
            scale = float(rng.choice([rng.uniform(0.6, 0.72), rng.uniform(1.3, 1.45)])) if src and rng.random() < 0.5 \
                else float(rng.uniform(0.8, 1.2))
        size = _size(t, scale)
        pos = _free_spot(rng, t, size, placed)
        if pos is None:
            continue
        oid = f"distractor_{k}"
        d: dict[str, Any] = {"id": oid, "type": t, "position": list(pos), "size": size,
                             "yaw_deg": float(rng.uniform(-180, 180))}
        if twin and k == 0:
            rgb = np.clip(np.asarray(src.color) + twin_rng.normal(0, 0.03, 3), 0.02, 0.98)
            d["color"], names[oid] = [round(float(x), 3) for x in rgb], names[src.id]
        elif src is not None and rng.random() < 0.35 and src.id in names:
            rgb = np.clip(np.asarray(src.color) + rng.normal(0, 0.03, 3), 0.02, 0.98)
            d["color"], names[oid] = [round(float(x), 3) for x in rgb], names[src.id]  # same word, new paint
        else:
            d["color"], names[oid] = _colour(rng, words)
        if t == "fruit":
            d["shape"] = FRUIT_SHAPES[int(rng.integers(len(FRUIT_SHAPES)))]
        raw.append(d)
        placed.append(ObjectSpec(oid, t, pos, tuple(d["color"]), size=size))
    data["scene"]["randomize"] = {"position_jitter_m": 0.03, "yaw_jitter_deg": 40}
    scn = apply_randomization(parse_scenario(data, str(path)), int(rng.integers(1 << 30)))
    return scn, names


def render(scn: Any, names: dict[str, str], split: str, seed: int) -> tuple[Observation, list[SceneObject]]:
    """One camera frame of the scene (labels included) and its objects' truth."""
    from bridgeact.runtime._pb import p
    from bridgeact.runtime.world import World

    rng = np.random.default_rng([SPLITS[split], seed, 11])
    w = World(scn, renderer="tiny")
    try:
        cam = w.camera
        cam.set_pose(cam.eye + rng.normal(0, [0.05, 0.08, 0.05]), cam.target + rng.normal(0, 0.03, 3))
        cam.spec.depth_noise_m = float(rng.choice([0.0, 0.0, 0.0, 0.001, 0.002]))
        movable = [o for o in scn.objects if o.type in MOVABLE and not o.contents]
        if movable and rng.random() < 0.2:  # one object in the air, as if held
            b = w.objects[movable[int(rng.integers(len(movable)))].id].body
            pos, quat = p.getBasePositionAndOrientation(b, physicsClientId=w.cid)
            p.resetBasePositionAndOrientation(b, [pos[0], pos[1], pos[2] + rng.uniform(0.04, 0.2)], quat,
                                              physicsClientId=w.cid)
        obs = w.observe()
        objects = []
        for spec in scn.objects:
            oid = spec.id
            vals = [v for v, n in obs.labels.items() if n == oid or n.startswith(oid + "/")]
            parts = {n.split("/", 1)[1]: int(np.isin(obs.seg, [v]).sum()) for v, n in obs.labels.items()
                     if n.startswith(oid + "/")}
            xy = w.object_pose(oid)[:2, 3]
            objects.append(SceneObject(oid, spec.type, names.get(oid, "gray"), tuple(spec.color),
                                       (float(xy[0]), float(xy[1])), _volume(spec.type, spec.size),
                                       int(np.isin(obs.seg, vals).sum()), parts, spec.shape))
        return obs, objects
    finally:
        w.close()


def scenes(where: str | Path, split: str, count: int, seed: int, twins: float = 0.0
           ) -> Iterator[tuple[str, int, Observation, list[SceneObject]]]:
    """`count` scenes of `split`, scene i from scenario file i mod (number of files), seed `seed + i`
    (`twins`: see `sample_scenario`)."""
    files = scenario_files(where)
    for i in range(count):
        path = files[(seed + i) % len(files)]
        scn, names = sample_scenario(path, split, seed + i, twins)
        obs, objects = render(scn, names, split, seed + i)
        yield path.stem, seed + i, obs, objects


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bridgeact.runtime.grounding_scenes", description=__doc__.split("\n")[0])
    ap.add_argument("--scenarios", default="scenarios", help="a directory of scenario YAMLs (or one file)")
    ap.add_argument("--split", choices=tuple(SPLITS), default="train")
    ap.add_argument("--count", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", required=True, help="output directory for frame_<seed>.npz files")
    ap.add_argument("--twins", type=float, default=0.0,
                    help="share of scenes (0..1) whose first distractor is a scaled same-type, same-word twin")
    a = ap.parse_args(argv)
    if not 0.0 <= a.twins <= 1.0:
        ap.exit(2, f"grounding_scenes: --twins must be in [0, 1], got {a.twins}; pass a share such as 0.5.\n")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    for name, s, obs, objects in scenes(a.scenarios, a.split, a.count, a.seed, a.twins):
        save_frame(out / f"frame_{s:06d}.npz", obs, objects, scenario=name, seed=s, split=a.split)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
