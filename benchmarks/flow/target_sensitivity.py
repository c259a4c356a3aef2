"""Does the tool's predicted motion follow the target? (issue 6: cut and hang_on need the tool brought
to where the target is, to about a centimetre.)

For N clips of an op, each checkpoint predicts the clip as recorded and again with the target moved by
`--shift` metres along world x and along world y: the target queries, their flow rows and the scene points
within 2 cm of a target query and not within 2 cm of a tool query all move (the 32 target queries do not
cover the object, so a few of its scene points may stay behind: a lower bound on what a model could
see). Reported per checkpoint: how far the tool rows' mean predicted displacement (first → last frame) changed, as a fraction of the shift (1: the tool follows the target
fully; 0: it ignores where the target is). Same clips, seeds and M for every checkpoint. Also by how far
the tool starts from the target (horizontal distance between the role centroids at the clip's first
frame, `--bins`): the last approach (the near bins) is where following decides cut and hang_on, and
the median over all clips is mostly the carry from afar.

Also, on clips that start right after a perturbation of `data record --perturb` (the correction: the
episode folders' meta.json `skip` windows), how much of the demonstrated horizontal correction the
prediction makes (`--episodes` folder).

  python benchmarks/flow/target_sensitivity.py --data data/c12/ds --episodes data/c12/ep --op cut \
      --checkpoint shipped=flow/weights/bridgeact_flow.safetensors --checkpoint new=runs/x.safetensors --json out.json
"""
from __future__ import annotations

import argparse
import glob
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))


def _moved_target(s: dict, shift: np.ndarray) -> dict:
    """The clip with its target (queries, flow rows, nearby scene points) moved by shift (3,):
    `flow.augment.shift_target`, the training augmentation's move (the tool's recorded rows, which
    bend with it, are not read here)."""
    from bridgeact.flow.augment import shift_target

    nt = len(s["tool"])
    roles = (np.arange(len(s["flow"])) >= nt).astype(np.int64)
    scene, flow = shift_target(s["scene"], s["tool"], s["flow"], roles, shift)
    return dict(s, scene=scene, target=flow[nt:, 0].copy(), flow=flow)


def _start_distance(flow: np.ndarray, nt: int) -> float:
    """Horizontal distance (m) between the tool rows' and the target rows' centroids at the first frame."""
    return float(np.linalg.norm((flow[:nt, 0].mean(0) - flow[nt:, 0].mean(0))[:2]))


def _by_distance(dist: list[float], vals: list[float], edges: list[float]) -> dict[str, dict]:
    d, v = np.asarray(dist), np.asarray(vals)
    out = {}
    for lo, hi in zip(edges[:-1], edges[1:]):
        m = (d >= lo) & (d < hi)
        out[f"{lo * 100:g}-{hi * 100:g}cm"] = {"clips": int(m.sum()),
                                                "median": round(float(np.median(v[m])), 3) if m.any() else None}
    return out


def _tool_disp(flow: np.ndarray, nt: int) -> np.ndarray:
    return flow[:nt, -1].mean(0) - flow[:nt, 0].mean(0)


def main(argv: list[str] | None = None) -> int:
    from tqdm import tqdm

    from bridgeact.flow.dataset import FlowDataset, float32_sample
    from bridgeact.flow.model.evaluate import to_query
    from bridgeact.flow.model.predictor import DiffusionFlow

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--split", default="train")
    ap.add_argument("--op", default="cut")
    ap.add_argument("--n", type=int, default=30)
    ap.add_argument("--shift", type=float, default=0.04)
    ap.add_argument("--episodes", default=None, help="the episode folders (meta.json skip windows): correction clips")
    ap.add_argument("--checkpoint", action="append", required=True, metavar="NAME=PATH")
    ap.add_argument("--bins", default="0,0.05,0.1,0.2,1", help="start-distance bin edges (m) for the by-distance table")
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    ds = FlowDataset(a.data, a.split)
    ops = np.array(ds.ops())
    idx = np.random.default_rng(0).permutation(np.flatnonzero(ops == a.op))[: a.n]
    preds = {n: DiffusionFlow(checkpoint=p, num_threads=2) for n, p in (c.split("=", 1) for c in a.checkpoint)}
    follow: dict[str, list[float]] = {n: [] for n in preds}
    dist: list[float] = []  # per clip, twice (x and y shifts), matching follow's entries
    for i in tqdm(idx, desc="shifted target", leave=False):
        s = float32_sample(ds[int(i)])
        nt = len(s["tool"])
        dist += [_start_distance(s["flow"], nt)] * 2
        for n, p in preds.items():
            base = _tool_disp(p.predict(to_query(s), seed=1), nt)
            for axis in (0, 1):
                shift = np.zeros(3, np.float32)
                shift[axis] = a.shift
                moved = _tool_disp(p.predict(to_query(_moved_target(s, shift)), seed=1), nt)
                follow[n].append(float((moved - base) @ shift / a.shift ** 2))
    out: dict = {"data": a.data, "split": a.split, "op": a.op, "clips": len(idx), "shift_m": a.shift,
                 "follow_fraction": {n: {"median": round(float(np.median(v)), 3), "mean": round(float(np.mean(v)), 3)}
                                     for n, v in follow.items()}}
    edges = [float(x) for x in a.bins.split(",")]
    out["follow_by_start_distance"] = {n: _by_distance(dist, v, edges) for n, v in follow.items()}
    print(f"{a.op}: tool motion change / target shift ({a.shift * 100:g} cm in x and in y, {len(idx)} clips): " +
          ", ".join(f"{n} median {v['median']:.2f}" for n, v in out["follow_fraction"].items()))
    for b in next(iter(out["follow_by_start_distance"].values())):
        print(f"  tool starting {b} from the target: " + ", ".join(
            f"{n} {t[b]['median']} ({t[b]['clips'] // 2} clips)" for n, t in out["follow_by_start_distance"].items()))
    if a.episodes:
        pushed = {}  # episode → when its push ended (s); the scripts push once
        for f in glob.glob(os.path.join(a.episodes, "*", "meta.json")):
            skip = json.load(open(f)).get("skip")
            if skip:
                pushed[os.path.basename(os.path.dirname(f))] = float(skip[0][1])
        eps, t0 = ds.column("episode"), ds.column("t0_s")
        corr = [k for k in range(len(ds)) if ops[k] == a.op and str(eps[k]) in pushed
                and pushed[str(eps[k])] - 0.01 <= float(t0[k]) < pushed[str(eps[k])] + 0.5][: a.n]
        made: dict[str, list[float]] = {n: [] for n in preds}
        for k in tqdm(corr, desc="corrections", leave=False):
            s = float32_sample(ds[k])
            nt = len(s["tool"])
            g = _tool_disp(s["flow"], nt)[:2]
            if np.linalg.norm(g) < 0.01:
                continue
            for n, p in preds.items():
                made[n].append(float(_tool_disp(p.predict(to_query(s), seed=k), nt)[:2] @ g / (g @ g)))
        out["correction_made"] = {n: {"clips": len(v), "median": round(float(np.median(v)), 3) if v else None}
                                  for n, v in made.items()}
        print(f"{a.op}: share of the demonstrated horizontal correction predicted (clips right after a push): " +
              ", ".join(f"{n} median {v['median']} ({v['clips']} clips)" for n, v in out["correction_made"].items()))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
