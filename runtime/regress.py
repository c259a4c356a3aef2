"""Regression runner: scenario files × seeds → success table + CONTRACTS §4 JSON."""
from __future__ import annotations

import multiprocessing as mp
from pathlib import Path
from typing import Any, Callable, Sequence

from tqdm import tqdm


def collect(paths: Sequence[str]) -> list[Path]:
    out: list[Path] = []
    for p in map(Path, paths):
        out += sorted(p.glob("*.yaml")) if p.is_dir() else [p]
    return out


def _one(job: tuple) -> dict[str, Any]:
    from runtime.executor import RunOptions, run_steps

    scn, steps, seed, policy, grounder, flow, embodiment = job
    return run_steps(scn, steps, RunOptions(seed=seed, policy=policy, grounder=grounder, flow=flow,
                                            embodiment=embodiment))


def regress(scns: list, seeds: int, jobs: int, policy: str, grounder: str, flow: str,
            planner: str | None, resolve: Callable, embodiment: str = "franka") -> dict[str, Any]:
    work = []
    for scn in scns:
        steps = resolve(scn, planner)
        work += [(scn, steps, s, policy, grounder, flow, embodiment) for s in range(seeds)]
    if jobs > 1:
        with mp.get_context("spawn").Pool(jobs) as pool:
            results = list(tqdm(pool.imap(_one, work), total=len(work), desc="regress"))
    else:
        results = [_one(j) for j in tqdm(work, desc="regress")]
    summary: dict[str, dict[str, int]] = {}
    for r in results:
        s = summary.setdefault(r["scenario"], {"success": 0, "runs": 0})
        s["runs"] += 1
        s["success"] += int(r["success"])
    return {"results": results, "summary": summary,
            "options": {"policy": policy, "grounder": grounder, "flow": flow, "seeds": seeds,
                        "embodiment": embodiment}}


def format_table(report: dict[str, Any]) -> str:
    o = report["options"]
    head = f"policy={o['policy']} grounder={o['grounder']} flow={o['flow']} seeds={o['seeds']}"
    if o.get("embodiment", "franka") != "franka":
        head += f" embodiment={o['embodiment']}"
    rows = [head, f"{'scenario':<32} {'success':>9}", "-" * 42]
    for name, s in report["summary"].items():
        rows.append(f"{name:<32} {s['success']:>4}/{s['runs']:<4}")
    fails: dict[str, int] = {}
    for r in report["results"]:
        if r["failure"]:
            key = f"{r['scenario']}: {r['failure']['reason'][:70]}"
            fails[key] = fails.get(key, 0) + 1
    if fails:
        rows += ["", "failures:"] + [f"  {n}× {k}" for k, n in sorted(fails.items(), key=lambda x: -x[1])]
    return "\n".join(rows)
