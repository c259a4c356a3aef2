"""`bridgeact eval-flow`: ADE / FDE (cm) of the flow model and its baselines on held-out object instances.

  bridgeact eval-flow [--checkpoint P] [--data D] [--samples 10] [--baselines zero,keypoint,cvae]
                      [--cvae-steps N] [--ablation NAME=CKPT ...] [--pictures DIR] --json OUT

Defaults: the shipped checkpoint `flow/weights/bridgeact_flow.safetensors` and the shipped held-out set
`flow/weights/heldout/` (the data engine's test split: object instances never seen in training), so it
runs on a fresh clone without data/.

Metrics per predictor (General Flow reporting): `ade_cm` / `fde_cm` = the mean over the M samples of each
sample's ADE / FDE (then over the held-out samples); `best_of_M_ade_cm` / `best_of_M_fde_cm` = the best of
the M samples per held-out sample; `mean_pred_ade_cm` / `mean_pred_fde_cm` = ADE / FDE of the per-query mean
of the M samples (what `DiffusionFlow.predict` returns at run time with its own M). Deterministic
predictors (zero, keypoint) have one sample, so all three coincide.

Baselines, computed / trained on the same data in the same run:
  zero      no motion (every frame = the current position)
  keypoint  the hand-written straight-line keypoint flow (`flow.keypoint`)
  cvae      General-Flow-style CVAE on the same encoder (`flow.cvae`), trained here on the `train` split of
            `--train-data` for `--cvae-steps` steps (≤ `--cvae-minutes`), only when `--train-data` is given;
            otherwise it loads `--cvae-checkpoint` (the one trained by the reference run).

latency_ms: median wall time of one `DiffusionFlow.predict` (the checkpoint's M and DDIM steps unless
`--latency-samples/--latency-steps`), 128 queries (32 tool + 96 target), 2048 scene points, 1 torch thread.
"""
from __future__ import annotations

import json
import math
import os
import sys
import time
from typing import Any, Sequence

import numpy as np
import torch

from bridgeact.flow.model.evaluate import ade_fde, latency_ms, to_query

from bridgeact.flow.evaluate_args import DEFAULT_CKPT, DEFAULT_CVAE, DEFAULT_DATA, DEFAULT_TRAIN, ROOT, WEIGHTS  # noqa: F401


# ----------------------------------------------------------------------------- data

def load_split(root: str, split: str = "test", limit: int = 0) -> list[dict[str, Any]]:
    """Samples of `split` of a dataset dir (shards may store the scene as float16) as float32 dicts."""
    from bridgeact.flow.dataset import FlowDataset

    ds = FlowDataset(root, split)
    n = len(ds) if limit <= 0 else min(limit, len(ds))
    out = []
    for i in range(n):
        s = dict(ds[i])
        for k in ("scene", "tool", "target", "flow"):
            s[k] = np.asarray(s[k], np.float32)
        out.append(s)
    return out


def write_heldout(samples: Sequence[dict[str, Any]], root: str, source: str = "") -> dict[str, Any]:
    """Compact held-out set in the `flow.dataset` shard layout (one compressed shard, scene as float16:
    0.5 mm at 1 m; tool / target / flow stay float32), readable by `FlowDataset(root, "test")`."""
    os.makedirs(root, exist_ok=True)
    arrays: dict[str, np.ndarray] = {}
    for key, dt in (("scene", np.float16), ("tool", np.float32), ("target", np.float32), ("flow", np.float32)):
        arrs = [np.asarray(s[key]) for s in samples]
        off = np.zeros(len(arrs) + 1, np.int64)
        off[1:] = np.cumsum([len(a) for a in arrs])
        arrays[key], arrays[key + "_off"] = np.concatenate(arrs).astype(dt), off
    for key in ("text", "op", "episode", "object_instance"):
        arrays[key] = np.array([str(s[key]) for s in samples])
    np.savez_compressed(os.path.join(root, "heldout.npz"), **arrays)
    man = {"shards": ["heldout.npz"], "split": {"test": list(range(len(samples)))}, "n": len(samples),
           "horizon": int(samples[0]["flow"].shape[1]), "scene_dtype": "float16", "source": source,
           "object_instances": sorted({str(s["object_instance"]) for s in samples})}
    with open(os.path.join(root, "manifest.json"), "w") as f:
        json.dump(man, f)
    return man


def pick_spread(samples: Sequence[dict[str, Any]], ops: Sequence[str], per_group: int) -> list[dict[str, Any]]:
    """Up to `per_group` clips of each (op, demonstration) group, evenly spaced along the group (so both
    cameras and the whole motion are in), in input order; only clips of `ops`."""
    groups: dict[tuple[str, str], list[int]] = {}
    for i, s in enumerate(samples):
        if s["op"] in ops:  # episode "<op>_<seed>_<index>_<camera>": one demonstration per (op, seed, index)
            groups.setdefault((str(s["op"]), str(s["episode"]).rsplit("_", 1)[0]), []).append(i)
    keep: list[int] = []
    for idx in groups.values():
        n = min(per_group, len(idx))
        keep += [idx[j] for j in np.linspace(0, len(idx) - 1, n).round().astype(int)]
    return [samples[i] for i in sorted(set(keep))]


def extend_heldout(root: str, samples: Sequence[dict[str, Any]], source: str) -> dict[str, Any]:
    """Append `samples` to the held-out set at `root`; its clips keep their indices and values (the float16
    scene round-trips exactly), so figures on them stay comparable. The manifest keeps its build record and
    lists each part (`parts`: source and index range)."""
    with open(os.path.join(root, "manifest.json")) as f:
        old_man = json.load(f)
    old = load_split(root, "test")
    parts = old_man.get("parts") or [{"source": old_man.get("source", ""), "start": 0, "n": len(old)}]
    parts = [*parts, {"source": source, "start": len(old), "n": len(samples)}]
    man = write_heldout([*old, *samples], root, source="; ".join(p["source"] for p in parts))
    man.update({k: v for k, v in old_man.items() if k == "build"}, parts=parts)
    with open(os.path.join(root, "manifest.json"), "w") as f:
        json.dump(man, f)
    return man


# ----------------------------------------------------------------------------- scoring

def score(predictor: Any, samples: Sequence[dict[str, Any]], n_samples: int, seed: int = 0) -> list[dict[str, float]]:
    """Per held-out sample: mean-of-M, best-of-M and mean-prediction ADE / FDE (cm).

    `predictor.sample(query, seed, M)` → (M, Nq, T, 3) when it has one, else `.predict` (one sample)."""
    rows = []
    for i, s in enumerate(samples):
        q, gt = to_query(s), s["flow"]
        if hasattr(predictor, "sample"):
            flows = predictor.sample(q, seed + i, n_samples)
        else:
            flows = predictor.predict(q, seed + i)[None]
        per = np.array([ade_fde(f, gt) for f in flows])  # (M, 2)
        best = per[int(per[:, 0].argmin())]
        mean_pred = ade_fde(flows.mean(0), gt)
        rows.append({"op": s["op"], "ade": float(per[:, 0].mean()), "fde": float(per[:, 1].mean()),
                     "best_ade": float(best[0]), "best_fde": float(best[1]),
                     "mean_ade": mean_pred[0], "mean_fde": mean_pred[1]})
    return rows


def summarise(rows: Sequence[dict[str, float]]) -> dict[str, float]:
    if not rows:
        return {"ade_cm": math.nan, "fde_cm": math.nan, "n": 0}
    m = lambda k: float(np.mean([r[k] for r in rows]))  # noqa: E731
    return {"ade_cm": m("ade"), "fde_cm": m("fde"), "best_of_M_ade_cm": m("best_ade"), "best_of_M_fde_cm": m("best_fde"),
            "mean_pred_ade_cm": m("mean_ade"), "mean_pred_fde_cm": m("mean_fde"), "n": len(rows)}


def _zero_predictor(horizon: int) -> Any:
    class _Z:
        def predict(self, q: Any, seed: int = 0) -> np.ndarray:
            return np.repeat(q.queries.astype(np.float32)[:, None], horizon, axis=1)

    return _Z()


# ----------------------------------------------------------------------------- pictures

def render_pair(sample: dict[str, Any], pred: np.ndarray, title: str, max_queries: int = 48) -> np.ndarray:
    """Ground truth (top) and predicted flow (bottom), oblique + top views (flow.data.show)."""
    import cv2

    from bridgeact.flow.data.show import render_sample

    nt = len(sample["tool"])
    rng = np.random.default_rng(0)
    sel_t = np.sort(rng.choice(nt, min(nt, max_queries // 2), replace=False))
    ng = len(sample["target"])
    sel_g = nt + np.sort(rng.choice(ng, min(ng, max_queries - len(sel_t)), replace=False))
    sel = np.r_[sel_t, sel_g]
    imgs = []
    for label, flow in (("ground truth", sample["flow"]), (title, pred)):
        s = dict(sample, flow=flow[sel], tool=flow[sel_t, 0], target=flow[sel_g, 0])
        s["text"] = f"{label}: {sample['text']}"
        s.setdefault("camera", "-")
        imgs.append(render_sample(s, width=960, height=400))
    img = np.vstack(imgs)
    cv2.rectangle(img, (0, 0), (img.shape[1] - 1, img.shape[0] - 1), (180, 180, 180), 1)
    return img


def pictures(predictor: Any, samples: Sequence[dict[str, Any]], out_dir: str, n: int, seed: int = 0) -> list[str]:
    """One PNG per op (first held-out sample of each op, up to n): ground truth vs mean of M samples."""
    import cv2

    os.makedirs(out_dir, exist_ok=True)
    seen: dict[str, int] = {}
    for i, s in enumerate(samples):
        if s["op"] not in seen:
            seen[s["op"]] = i
    paths = []
    for op, i in list(sorted(seen.items()))[:n]:
        s = samples[i]
        flows = predictor.sample(to_query(s), seed + i, 10)
        ade = float(np.mean([ade_fde(f, s["flow"])[0] for f in flows]))
        img = render_pair(s, flows.mean(0), f"model (mean of 10, ADE {ade:.1f} cm)")
        p = os.path.join(out_dir, f"{op}.png")
        cv2.imwrite(p, img)
        paths.append(p)
    return paths


# ----------------------------------------------------------------------------- CLI

def _finite(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_finite(v) for v in x]
    return x


def main(argv: Sequence[str] | None = None) -> int:
    from bridgeact.flow.evaluate_args import build_parser

    return run(build_parser().parse_args(argv))


class _BadInput(Exception):
    """A missing file, an unknown baseline or an empty split: one line on stderr, exit 2."""


def _log(msg: str) -> None:
    print(f"[eval-flow] {msg}", file=sys.stderr, flush=True)


def _on_horizon(predictor: Any, horizon: int) -> Any:
    """`predictor` whose flows (Nq, n, 3) with more frames than the clips' `horizon` (the keypoint baseline's door
    arcs: one frame per arc step over the whole motion) are cut to `horizon` frames evenly spaced along them."""
    class _H:
        def predict(self, q: Any, seed: int = 0) -> np.ndarray:
            flow = predictor.predict(q, seed)
            if flow.shape[1] == horizon:
                return flow
            return flow[:, np.linspace(0, flow.shape[1] - 1, horizon).round().astype(int)]

    return _H()


def _baselines(a: Any) -> list[str]:
    for p, what in ((a.checkpoint, "--checkpoint"), (os.path.join(a.data, "manifest.json"), "--data")):
        if not os.path.exists(p):
            raise _BadInput(f"{what}: {p} does not exist")
    baselines = [b for b in a.baselines.split(",") if b]
    unknown = sorted(set(baselines) - {"zero", "keypoint", "cvae"})
    if unknown:
        raise _BadInput(f"unknown baseline(s) {', '.join(unknown)}; known: zero, keypoint, cvae")
    return baselines


def _cvae(a: Any, cfg: Any) -> tuple[Any, Any, dict[str, Any]]:
    """The CVAE baseline: trained here when --train-data is given, else loaded from --cvae-checkpoint
    → (net, its config, info)."""
    from bridgeact.flow.cvae import load_cvae, save_cvae, train_cvae

    train_root = a.train_data or ""  # trained only when asked (--train-data), never because a folder exists
    if a.cvae_steps > 0 and train_root:
        if not os.path.exists(os.path.join(train_root, "manifest.json")):
            raise _BadInput(f"--train-data: {train_root} has no manifest.json")
        _log(f"cvae: training {a.cvae_steps} steps (at most {a.cvae_minutes:g} min) on {train_root}")
        from bridgeact.flow.dataset import FlowDataset

        train_set = FlowDataset(train_root, "train")
        t = time.time()
        cvae_net, cinfo = train_cvae(cfg, train_set, a.cvae_steps, beta=a.cvae_beta, seed=a.seed,
                                     max_seconds=a.cvae_minutes * 60)
        cinfo.update({"source": f"trained in this run on {train_root} (train split, {len(train_set)} samples)",
                      "train_samples": len(train_set)})
        _log(f"cvae trained: {cinfo['steps']} steps in {time.time() - t:.0f} s")
        if a.cvae_out:
            save_cvae(a.cvae_out, cvae_net, cfg, cinfo)
        return cvae_net, cfg, cinfo
    if not os.path.exists(a.cvae_checkpoint):
        raise _BadInput(f"no --cvae-checkpoint {a.cvae_checkpoint} (or train one: --train-data DIR)")
    _log(f"cvae: loading {a.cvae_checkpoint} (--train-data DIR trains one in this run instead)")
    cvae_net, cvae_cfg, cinfo = load_cvae(a.cvae_checkpoint)
    cinfo["source"] = f"loaded {a.cvae_checkpoint} ({cinfo.get('source', '')})"
    return cvae_net, cvae_cfg, cinfo


def _score_baselines(a: Any, baselines: Sequence[str], model: Any, cfg: Any, samples: Sequence[dict[str, Any]],
                     rows: dict[str, list[dict[str, float]]]) -> dict[str, Any]:
    """Each baseline's rows into `rows` → extras (the CVAE's training or loading info)."""
    from bridgeact.flow.base import make_flow

    extras: dict[str, Any] = {}
    horizon = cfg.model.horizon
    if "zero" in baselines:
        rows["zero"] = score(_zero_predictor(horizon), samples, 1)
    if "keypoint" in baselines:
        rows["keypoint"] = score(_on_horizon(make_flow("keypoint", horizon=horizon), horizon), samples, 1)
    if "cvae" in baselines:
        from bridgeact.flow.cvae import CVAEFlow

        cvae_net, cvae_cfg, cinfo = _cvae(a, cfg)
        extras["cvae"] = cinfo
        rows["cvae"] = score(CVAEFlow(cvae_net, cvae_cfg, text_encoder=model.text), samples, a.samples, a.seed)
    return extras


def _ablations(a: Any, model: Any, samples: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Each --ablation NAME=CKPT scored like the model, with its per-op ADE."""
    from bridgeact.flow.model.checkpoint import load_checkpoint
    from bridgeact.flow.model.predictor import DiffusionFlow

    ablations: dict[str, Any] = {}
    for spec in a.ablation:
        name, _, path = spec.partition("=")
        anet, acfg, ainfo = load_checkpoint(path)
        ap_ = DiffusionFlow(net=anet, cfg=acfg, sample_steps=a.sample_steps, text_encoder=model.text)
        arows = score(ap_, samples, a.samples, a.seed)
        ablations[name] = {**summarise(arows), "checkpoint": path, "step": ainfo["step"],
                           "fusion": acfg.model.fusion, "motion_weighting": acfg.loss.motion_weighting,
                           "per_op_ade_cm": {op: float(np.mean([r["ade"] for r in arows if r["op"] == op]))
                                             for op in sorted({r["op"] for r in arows})}}
        _log(f"ablation {name}: {ablations[name]['ade_cm']:.3f} cm")
    return ablations


def _per_op(samples: Sequence[dict[str, Any]], rows: dict[str, list[dict[str, float]]]) -> dict[str, Any]:
    per_op: dict[str, Any] = {}
    for op in sorted({s["op"] for s in samples}):
        per_op[op] = {"n": sum(s["op"] == op for s in samples)}
        for name, rs in rows.items():
            d = summarise([r for r in rs if r["op"] == op])
            per_op[op][name] = {k: d[k] for k in ("ade_cm", "fde_cm", "best_of_M_ade_cm")}
    return per_op


def _latency(a: Any, net: Any, cfg: Any, model: Any) -> dict[str, Any]:
    """latency_ms (+ latency details) of one DiffusionFlow.predict on 1 thread, or latency_ms None."""
    from bridgeact.flow.model.predictor import DiffusionFlow

    if a.latency_repeats <= 0:
        return {"latency_ms": None}
    lat_pred = DiffusionFlow(net=net, cfg=cfg, n_samples=a.latency_samples, sample_steps=a.latency_steps,
                             num_threads=1, text_encoder=model.text)
    lat = latency_ms(lat_pred, n_query=128, n_scene=2048, repeats=a.latency_repeats, seed=a.seed)
    return {"latency_ms": lat["median_ms"],
            "latency": {**lat, "samples_M": lat_pred.n_samples, "ddim_steps": lat_pred.sample_steps,
                        "n_query": 128, "n_scene": 2048, "target_ms": 50.0, "met": bool(lat["median_ms"] <= 50.0)}}


def _write(report: dict[str, Any], out: str) -> None:
    text = json.dumps(report, indent=1)
    if out != "-":
        os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
        with open(out, "w") as f:
            f.write(text + "\n")
    print(json.dumps({k: report[k] for k in ("model", "baselines", "latency_ms") if k in report}))


def run(a: Any) -> int:
    """Score per parsed `bridgeact eval-flow` arguments (flow/evaluate_args.py)."""
    try:
        return _evaluate(a)
    except _BadInput as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


def _evaluate(a: Any) -> int:
    from bridgeact.flow.model.checkpoint import load_checkpoint
    from bridgeact.flow.model.predictor import DiffusionFlow

    baselines = _baselines(a)
    torch.set_num_threads(max(1, a.threads))
    t_start = time.time()
    samples = load_split(a.data, a.split, a.limit)
    if not samples:
        raise _BadInput(f"no samples in split `{a.split}` of {a.data}")
    net, cfg, info = load_checkpoint(a.checkpoint)
    model = DiffusionFlow(net=net, cfg=cfg, sample_steps=a.sample_steps)
    _log(f"{len(samples)} held-out samples from {a.data} ({a.split}); model {a.checkpoint} step {info['step']}")

    rows: dict[str, list[dict[str, float]]] = {}
    t = time.time()
    rows["model"] = score(model, samples, a.samples, a.seed)
    _log(f"model: {summarise(rows['model'])['ade_cm']:.3f} cm [{time.time() - t:.1f} s]")
    extras = _score_baselines(a, baselines, model, cfg, samples, rows)
    ablations = _ablations(a, model, samples)
    report: dict[str, Any] = {
        "model": {**summarise(rows["model"]), "checkpoint": a.checkpoint, "step": info["step"],
                  "samples_M": a.samples, "ddim_steps": model.sample_steps, "preset": cfg.name},
        "baselines": {name: summarise(rows[name]) for name in baselines},
        "per_op": _per_op(samples, rows),
    }
    if baselines:
        best = min(baselines, key=lambda b: report["baselines"][b]["ade_cm"])
        ratio = report["model"]["ade_cm"] / report["baselines"][best]["ade_cm"]
        report["vs_best_baseline"] = {"baseline": best, "ade_ratio": ratio, "target": 0.8, "met": bool(ratio <= 0.8)}
    if ablations:
        report["ablations"] = ablations
    report.update(_latency(a, net, cfg, model))
    if a.pictures:
        report["pictures"] = pictures(model, samples, a.pictures, a.n_pictures, a.seed)
    report["data"] = {"path": a.data, "split": a.split, "n": len(samples), "ops": sorted({s["op"] for s in samples}),
                      "object_instances": sorted({s["object_instance"] for s in samples})}
    report["extras"] = {**extras, "seconds": round(time.time() - t_start, 1), "threads": a.threads}
    _write(_finite(report), a.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
