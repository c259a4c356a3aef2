"""What one demonstration of the recorder (`runtime.record`) draws before it runs: its split, an object
instance per object from that split's pool (size and colour jitter; the split is by instance, so every episode
of an instance is in the same split) and a layout that fits them, all from one stream seeded by (recorder seed,
op, index); and the text that names the objects in the task template."""
from __future__ import annotations

import copy
import hashlib
from dataclasses import dataclass
from typing import Any

import numpy as np

from bridgeact.skills.registry import OPS
from bridgeact.spec import NAMED_COLORS

PALETTE = ("red", "green", "blue", "yellow", "orange", "purple", "pink", "white", "gray", "brown", "cyan")
SPLIT_FRACTIONS = (("train", 0.7), ("val", 0.1), ("test", 0.2))
FURNITURE = ("oven", "cabinet", "drawer", "hook", "button")


def seed_hash(*parts: Any) -> int:
    """A stable 64-bit hash of the parts (their str, joined by /): seeds that do not depend on PYTHONHASHSEED."""
    return int.from_bytes(hashlib.sha1("/".join(map(str, parts)).encode()).digest()[:8], "little")


def instance_split(type_: str, k: int, n_instances: int) -> str:
    """Deterministic split of instance k of a type: a fixed permutation cut 70/10/20."""
    order = np.random.default_rng(seed_hash("split", type_) % 2**32).permutation(n_instances)
    rank = int(np.where(order == k)[0][0])
    n_test = max(1, round(0.2 * n_instances))
    n_val = max(1, round(0.1 * n_instances))
    return "test" if rank < n_test else "val" if rank < n_test + n_val else "train"


def make_instance(spec, k: int) -> None:
    """Turn an ObjectSpec into instance k of its type in place: size and colour jitter."""
    rng = np.random.default_rng(seed_hash("instance", spec.type, k) % 2**32)
    lo, hi = (0.9, 1.1) if spec.type in FURNITURE else (0.85, 1.15)
    size = {}
    for key, v in spec.size.items():
        size[key] = v if key == "wall" else float(v * rng.uniform(lo, hi))
    if spec.type in ("cup", "mug", "bottle") and "radius" in size:
        size["radius"] = min(size["radius"], 0.035)  # still fits between the fingers
    spec.size = size
    name = PALETTE[int(rng.integers(len(PALETTE)))]
    base = np.array(NAMED_COLORS[name])
    spec.color = tuple(float(c) for c in np.clip(base + rng.normal(0, 0.04, 3), 0, 1))
    spec.color_name = name


def object_text(spec) -> str:
    t = spec.type.replace("_", " ")
    return f"{spec.color_name} {t}" if spec.color_name else t


def task_text(op: str, tool: str, target: str) -> str:
    """The textual template the flow model reads, as the op's plugin writes it (`OpPlugin.task_text`)."""
    return OPS.get(op).task_text(tool, target)


@dataclass
class Episode:
    """One demonstration's draw: the scenario with its object instances and layout, the plan, the split."""
    base: Any  # the scenario as loaded
    scn: Any  # the instanced, randomised copy that runs
    steps: list  # the canonical plan
    split: str
    inst_names: dict[str, str]  # object id → "<type>_<k>"
    run_seed: int
    rng: np.random.Generator  # the recorder's stream: instances, layout, then cameras, texture, depth noise

    @property
    def main(self) -> Any:
        return self.steps[-1]


def draw_episode(op: str, scenario: str, index: int, seed: int, opts: Any) -> Episode:
    """One demonstration's split, object instances (from that split's pool) and a layout that fits them, all
    from one seeded stream (`opts`: the recorder's RecordOptions)."""
    from bridgeact.agent.plan import canonicalize
    from bridgeact.runtime.scenario import ScenarioError, apply_randomization, load_scenario

    rng = np.random.default_rng(np.random.SeedSequence([seed, seed_hash(op) % 2**31, index]))
    base = load_scenario(scenario)
    steps = canonicalize(base.steps, base.objects)  # inserts the grasp an op needs, as `bridgeact run` does
    split = rng.choice([s for s, _ in SPLIT_FRACTIONS], p=[f for _, f in SPLIT_FRACTIONS])
    scn = copy.deepcopy(base)
    if opts.max_time_s:
        scn.time_s = min(scn.time_s, opts.max_time_s)
    inst_names: dict[str, str] = {}
    for o in scn.objects:
        pool = [k for k in range(opts.n_instances) if instance_split(o.type, k, opts.n_instances) == split]
        k = int(rng.choice(pool))
        make_instance(o, k)
        inst_names[o.id] = f"{o.type}_{k:02d}"
    run_seed = int(rng.integers(0, 2**31 - 1))
    for _ in range(20):  # jittered sizes may not fit the randomised layout: redraw the layout
        try:
            apply_randomization(scn, run_seed)
            break
        except ScenarioError:
            run_seed = int(rng.integers(0, 2**31 - 1))
    return Episode(base, scn, steps, str(split), inst_names, run_seed, rng)
