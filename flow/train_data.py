"""The clips a training run sees: loading them (a dataset dir or `synthetic:N`), the clips a config leaves
out (`train.drop_clips`, `train.drop_return_ops`) and how often each is drawn (`train.op_balance`,
`train.turn_balance`, `train.boost_clips`)."""
from __future__ import annotations

import re
from typing import Any, Callable, Sequence

import numpy as np
import torch
from torch.utils.data import DistributedSampler, RandomSampler, WeightedRandomSampler

from bridgeact.flow.config import FlowConfig
from bridgeact.flow.dataset import FlowDataset, TrainView
from bridgeact.flow.synthetic import make_synthetic


def load_samples(data: str, cfg: FlowConfig, split: str = "train") -> Any:
    if data.startswith("synthetic:"):
        n = int(data.split(":", 1)[1])
        return make_synthetic(n, seed=cfg.train.seed, n_scene=max(cfg.train.n_scene, 64),
                              horizon=cfg.model.horizon)
    return FlowDataset(data, split)


def op_weights(samples: Any, balance: float) -> torch.Tensor:
    """(N,) sampling weights ∝ count(op)^-balance (1 = every op equally often)."""
    ops = samples.ops() if hasattr(samples, "ops") else [str(s["op"]) for s in samples]
    counts: dict[str, int] = {}
    for o in ops:
        counts[o] = counts.get(o, 0) + 1
    return torch.tensor([counts[o] ** -balance for o in ops], dtype=torch.double)


def clip_keys(samples: Any) -> list[str]:
    """"<op>:<episode>" per sample (what drop_clips / boost_clips match)."""
    if hasattr(samples, "column"):
        return [f"{o}:{e}" for o, e in zip(samples.column("op"), samples.column("episode"))]
    return [f"{s['op']}:{s.get('episode', '')}" for s in samples]


def drop_clips(samples: Any, pattern: str) -> tuple[Any, int]:
    """Samples whose "<op>:<episode>" does not match `pattern` (re.search), and how many were left out."""
    rx = re.compile(pattern)
    keep = [not rx.search(k) for k in clip_keys(samples)]
    if hasattr(samples, "subset"):
        return samples.subset(keep), keep.count(False)
    return [s for s, k in zip(samples, keep) if k], keep.count(False)


def drop_return(samples: Any, ops: Sequence[str]) -> tuple[Any, int]:
    """Samples without the `ops`' clips of the way back (`flow.data.phases`), and how many were left out."""
    from bridgeact.flow.data.phases import dataset_return_clips

    back = dataset_return_clips(samples, [o for o in ops if o])
    if hasattr(samples, "subset"):
        return samples.subset((~back).tolist()), int(back.sum())
    return [s for s, b in zip(samples, back) if not b], int(back.sum())


def boost_weights(samples: Any, pattern: str, boost: float) -> torch.Tensor:
    """(N,) sampling weight factors: `boost` for clips whose "<op>:<episode>" matches `pattern`, else 1."""
    rx = re.compile(pattern)
    return torch.tensor([boost if rx.search(k) else 1.0 for k in clip_keys(samples)], dtype=torch.double)


def turn_weights(samples: Any, balance: float) -> torch.Tensor:
    """(N,) sampling weight factors 1 + balance · min(turn, 60°) / 30° (turn: `tool_turn_deg`)."""
    from bridgeact.flow.dataset import tool_turn_deg

    if hasattr(samples, "tool_turns"):
        turns = samples.tool_turns()
    else:
        turns = [tool_turn_deg(np.asarray(s["flow"])[: len(s["tool"])]) for s in samples]
    return torch.tensor([1.0 + balance * min(float(t), 60.0) / 30.0 for t in turns], dtype=torch.double)


def training_samples(cfg: FlowConfig, samples: Any, say: Callable[[str], None]) -> Any:
    """`samples`, or cfg.train.data loaded, less the clips `drop_clips` and `drop_return_ops` leave out."""
    tc = cfg.train
    if samples is None:
        if not tc.data:
            raise ValueError("no training data: set `train.data` (a dataset dir or synthetic:N)")
        samples = load_samples(tc.data, cfg)
    if tc.drop_clips:
        samples, n_dropped = drop_clips(samples, tc.drop_clips)
        say(f"drop_clips={tc.drop_clips!r}: {n_dropped} clips left out")
    if tc.drop_return_ops:
        samples, n_dropped = drop_return(samples, tc.drop_return_ops.split(","))
        say(f"drop_return_ops={tc.drop_return_ops!r}: {n_dropped} clips of the way back left out")
    return samples


def make_sampler(tc: Any, view: TrainView, samples: Any, world: int, rank: int, step: int,
             say: Callable[[str], None]) -> Any:
    """DistributedSampler across ranks; else weighted (rare ops, turning clips, boosted clips drawn more often)
    or uniform, seeded by the step a resume starts at."""
    if world > 1:
        return DistributedSampler(view, num_replicas=world, rank=rank, shuffle=True, seed=tc.seed, drop_last=True)
    if tc.op_balance > 0 or tc.turn_balance > 0 or tc.boost_clips:
        weights = op_weights(samples, tc.op_balance)
        if tc.turn_balance > 0:
            weights = weights * turn_weights(samples, tc.turn_balance)
        if tc.boost_clips:
            boosted = boost_weights(samples, tc.boost_clips, tc.boost)
            weights = weights * boosted
            say(f"boost_clips={tc.boost_clips!r}: {int((boosted != 1.0).sum())} clips drawn {tc.boost:g}x as often")
        return WeightedRandomSampler(weights, num_samples=len(view), replacement=True,
                                     generator=torch.Generator().manual_seed(tc.seed + step))
    return RandomSampler(view, generator=torch.Generator().manual_seed(tc.seed + step))
