"""How long one closed-loop flow prediction takes: `DiffusionFlow.predict` as the skills call it.

The closed loop (`skills/behaviours.py`, `PredictFlow`) asks for 128 queries (96 tool + 32 target rows)
in a 2048-point interaction cloud, on one torch intra-op thread (`runtime.executor.runtime_flow`). Here
the queries are the shipped held-out clips' (the same sizes), cycled over `--clips` clips of every op, each
predicted with a new seed, after `--warmup` predictions:

    python benchmarks/flow/latency.py --checkpoint flow/weights/bridgeact_flow.safetensors \
        --repeats 60 --json benchmarks/flow/latency.json [--samples M --steps S --max-scene N --queries Q] \
        [--also M,S,N ...]

Reported per setting: median and p90 of the wall time and of the process CPU time of one prediction (ms).
CPU time is what one idle core would take; wall time also counts waiting for the core on a loaded machine.
`--samples/--steps/--max-scene/--queries` override the checkpoint's inference settings (M samples, DDIM steps,
the predictor's scene subsample, queries); left out, the checkpoint's own are used. Each `--also M,S,N` times
one more setting (M samples, S steps, N scene points kept) on the same queries, under `candidates`; `--ade`
adds each setting's held-out ADE at its own M (mean of M and of the mean; the whole set and each of the
manifest's parts), the measure a faster setting must not lose on.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

DEFAULT_CKPT = ROOT / "flow" / "weights" / "bridgeact_flow.safetensors"
DEFAULT_DATA = ROOT / "flow" / "weights" / "heldout"


def closed_loop_queries(samples: Sequence[dict[str, Any]], n_queries: int, n_scene: int, seed: int = 0) -> list[Any]:
    """FlowQuery per clip as the closed loop builds one: n_queries rows tool:target = 3:1 (with replacement
    when a clip has fewer rows), the scene subsampled to n_scene points when it has more."""
    from bridgeact.flow.base import FlowQuery

    rng = np.random.default_rng(seed)
    out = []
    for s in samples:
        nt = n_queries * 3 // 4
        tool, target, scene = s["tool"], s["target"], s["scene"]
        tq = tool[rng.choice(len(tool), nt, replace=len(tool) < nt)]
        gq = target[rng.choice(len(target), n_queries - nt, replace=len(target) < n_queries - nt)]
        if len(scene) > n_scene:
            scene = scene[np.sort(rng.choice(len(scene), n_scene, replace=False))]
        out.append(FlowQuery(scene=scene, tool=tq, target=gq, text=s["text"], op=s["op"]))
    return out


def one_per_op(samples: Sequence[dict[str, Any]], n: int) -> list[dict[str, Any]]:
    """Up to n clips, taken round-robin over the ops (so every op's text and geometry is in the mix)."""
    by_op: dict[str, list[dict[str, Any]]] = {}
    for s in samples:
        by_op.setdefault(str(s["op"]), []).append(s)
    out: list[dict[str, Any]] = []
    i = 0
    while len(out) < n and any(i < len(v) for v in by_op.values()):
        out += [v[i] for _, v in sorted(by_op.items()) if i < len(v)][: n - len(out)]
        i += 1
    return out


def stats(values_s: Sequence[float]) -> dict[str, float]:
    """Median and p90 of a list of seconds, in ms."""
    v = np.asarray(values_s, np.float64) * 1000.0
    return {"median_ms": round(float(np.median(v)), 2), "p90_ms": round(float(np.percentile(v, 90)), 2)}


def time_predict(predictor: Any, queries: Sequence[Any], repeats: int, warmup: int) -> dict[str, Any]:
    """Wall and process CPU time of `repeats` predictions, cycling over the queries."""
    for i in range(warmup):
        predictor.predict(queries[i % len(queries)], seed=i)
    wall, cpu = [], []
    for i in range(repeats):
        q = queries[i % len(queries)]
        t, c = time.perf_counter(), time.process_time()
        predictor.predict(q, seed=1000 + i)
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return {"wall": stats(wall), "cpu": stats(cpu), "repeats": repeats}


def heldout_ade(predictor: Any, samples: Sequence[dict[str, Any]], parts: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Held-out ADE (cm) at the predictor's own M: mean over the M samples (`mean_of_M`) and of their per-query
    mean (`of_the_mean`, what predict returns), on the whole set and on each manifest part (`start`, `n`)."""
    from bridgeact.flow.evaluate import score

    rows = score(predictor, samples, predictor.n_samples, 0)

    def summ(rs: Sequence[dict[str, float]]) -> dict[str, Any]:
        return {"mean_of_M": round(float(np.mean([r["ade"] for r in rs])), 4),
                "of_the_mean": round(float(np.mean([r["mean_ade"] for r in rs])), 4), "n": len(rs)}

    return {"all": summ(rows), "parts": [summ(rows[p["start"]:p["start"] + p["n"]]) for p in parts]}


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--checkpoint", default=str(DEFAULT_CKPT))
    p.add_argument("--data", default=str(DEFAULT_DATA), help="held-out set whose clips give the queries")
    p.add_argument("--samples", type=int, default=0, help="M (0: the checkpoint's)")
    p.add_argument("--steps", type=int, default=0, help="DDIM steps S (0: the checkpoint's)")
    p.add_argument("--scene", type=int, default=2048, help="scene points the closed loop sends")
    p.add_argument("--max-scene", type=int, default=0, help="the predictor's scene subsample (0: the checkpoint's)")
    p.add_argument("--queries", type=int, default=128, help="queries the closed loop sends (3:1 tool:target)")
    p.add_argument("--clips", type=int, default=20)
    p.add_argument("--repeats", type=int, default=60)
    p.add_argument("--warmup", type=int, default=5)
    p.add_argument("--also", action="append", default=[], metavar="M,S,N", help="another setting to time")
    p.add_argument("--ade", action="store_true", help="also score each setting's held-out ADE on --data")
    p.add_argument("--json", default="")
    a = p.parse_args(argv)
    for path, what in ((a.checkpoint, "--checkpoint"), (os.path.join(a.data, "manifest.json"), "--data")):
        if not os.path.exists(path):
            print(f"latency: {what} {path} does not exist; pass an existing checkpoint / held-out set folder.",
                  file=sys.stderr)
            return 2
    import torch

    torch.set_num_threads(1)
    from bridgeact.flow.evaluate import load_split
    from bridgeact.flow.model.predictor import DiffusionFlow

    model = DiffusionFlow(a.checkpoint, n_samples=a.samples or None, sample_steps=a.steps or None,
                          max_scene=a.max_scene or None, num_threads=1)
    samples = load_split(a.data, "test")
    with open(os.path.join(a.data, "manifest.json")) as f:
        parts = json.load(f).get("parts", [])
    queries = closed_loop_queries(one_per_op(samples, a.clips), a.queries, a.scene)
    res = time_predict(model, queries, a.repeats, a.warmup)
    if a.ade:
        res["heldout_ade_cm"] = heldout_ade(model, samples, parts)
    candidates = []
    for spec in a.also:
        m, s, n = (int(v) for v in spec.split(","))
        other = DiffusionFlow(net=model.net, cfg=model.cfg, n_samples=m, sample_steps=s, max_scene=n, num_threads=1,
                              text_encoder=model.text)
        cand = {"samples_M": m, "ddim_steps": s, "max_scene": n, **time_predict(other, queries, a.repeats, a.warmup)}
        if a.ade:
            cand["heldout_ade_cm"] = heldout_ade(other, samples, parts)
        candidates.append(cand)
    report = {"checkpoint": os.path.relpath(a.checkpoint, ROOT), "samples_M": model.n_samples,
              "ddim_steps": model.sample_steps, "scene_points": a.scene, "max_scene": model.max_scene,
              "queries": a.queries, "clips": len(queries), "threads": torch.get_num_threads(), **res,
              "load_average_1min": round(os.getloadavg()[0], 2), "target_cpu_ms": 30.0,
              "met": res["cpu"]["median_ms"] <= 30.0, "candidates": candidates}
    print(json.dumps(report))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(report, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
