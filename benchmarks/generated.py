"""The generated-scene benchmark, one command: generate a split, run five configurations side by side,
per op and for `multi`, with the failure reasons, into a results JSON (docs/generator.md).

    python benchmarks/generated.py --split test --count 20 --multi-count 30 --seed 0 --jobs 2

Columns (runtime/regress.py's configurations over the same scenes and seeds):
  default     the shipped defaults (learned flow, rgbd grounder, affordance policy)
  flow_alone  the learned flow with every hand-written aim constraint off (each op parameter with a
              `flow` choice set to it: cut.aim, hang_on.aim/heading, place.aim, pour.aim, pickup.lift,
              push.aim, open/close.aim, pull.aim); mechanism constraints kept. A scene whose plan has
              none of those ops (press) is the default's configuration to the letter: its default run
              is reported here too, marked "shared": "default"
  keypoint    flow=keypoint (the straight-line keypoint baseline)
  scripted    policy=scripted (the privileged demonstrator)
  oracle      the default with grounder=oracle (simulator segmentation)
  learned     the default with grounder=learned (the text-conditioned grounder, grounding/learned/)

`--columns a,b,...` runs a subset (default: all six); `flow_alone` needs `default` beside it.

Scenes with an instruction only (multi) are planned once by the default planner; a plan the planner
refuses counts as a failure of every column ("planner: ..."). The results go to
benchmarks/results/generated_<split>_<date>.json unless --json says otherwise.
"""
from __future__ import annotations

import argparse
import datetime as dt
import json
import sys
import tempfile
from pathlib import Path
from typing import Any, Sequence

ROOT = Path(__file__).resolve().parents[1]


def _flow_alone() -> str:
    """Every hand-written aim of the ops switched to the flow's own: each op parameter with a `flow` choice
    (cut.aim, hang_on.aim and .heading, place.aim, pour.aim, pickup.lift, push.aim, open/close.aim,
    pull.aim) set to `flow`; mechanism constraints (a held drawer in its plane, a door on its arc) stay."""
    from bridgeact.spec.ops import AFFORDANCES

    return ",".join(f"{op}.{p.name}=flow" for op, ps in AFFORDANCES.items() for p in ps
                    if p.choices and "flow" in p.choices)


COLUMNS = {"default": {}, "flow_alone": {"param": None}, "keypoint": {"flow": "keypoint"},
           "scripted": {"policy": "scripted"}, "oracle": {"grounder": "oracle"}, "learned": {"grounder": "learned"}}


def parse_columns(text: str) -> list[str]:
    """`default,oracle` → those columns in COLUMNS order; `all` → every one."""
    if text == "all":
        return list(COLUMNS)
    want = [c.strip() for c in text.split(",") if c.strip()]
    bad = [c for c in want if c not in COLUMNS]
    if bad or not want:
        raise ValueError(f"--columns: `{','.join(bad) or text}` is not a column; choose from {', '.join(COLUMNS)}")
    if "flow_alone" in want and "default" not in want:
        raise ValueError("--columns: `flow_alone` shares the default's runs of press scenes: add `default`")
    return [c for c in COLUMNS if c in want]


def _configs(names: Sequence[str] = tuple(COLUMNS)) -> list[dict[str, str]]:
    from bridgeact.spec import RUN_DEFAULTS

    base = {"policy": RUN_DEFAULTS["policy"], "grounder": RUN_DEFAULTS["grounder"], "flow": RUN_DEFAULTS["flow"],
            "embodiment": RUN_DEFAULTS["embodiment"], "param": ""}
    return [{**base, **{k: (v if v is not None else _flow_alone()) for k, v in COLUMNS[n].items()}} for n in names]


def group_of(name: str) -> str:
    """`pour_test_s0_0003` → `pour`; `hang_on_test_s0_0001` → `hang_on`."""
    return name.rsplit("_", 3)[0]


def _plan_all(scns: list, planner: str | None) -> tuple[dict[str, list], dict[str, str]]:
    """({scene name: its steps} for the scenes the planner could plan, {scene name: why it could not}).
    Each scene is planned once here; the columns run these steps."""
    from bridgeact.runtime.cli import BadInput
    from bridgeact.runtime.cli_commands import resolve_steps

    plans, refused = {}, {}
    for scn in scns:
        try:
            plans[scn.name] = resolve_steps(scn, planner)
        except BadInput as e:
            refused[scn.name] = f"planner: {e}"
    return plans, refused


def summarise(reports: list[dict[str, Any]], refused: dict[str, str], seeds: int,
              names: Sequence[str] = tuple(COLUMNS)) -> dict[str, Any]:
    """Per group and column: success, runs, failure reasons (counted)."""
    table: dict[str, dict[str, dict[str, Any]]] = {}
    for col, rep in zip(names, reports):
        for r in rep["results"]:
            cell = table.setdefault(group_of(r["scenario"]), {}).setdefault(col, {"success": 0, "runs": 0,
                                                                                 "failures": {}})
            cell["runs"] += 1
            cell["success"] += int(r["success"])
            if r["failure"]:
                why = f"{r['failure'].get('op', '?')}: {r['failure']['reason'][:90]}"
                cell["failures"][why] = cell["failures"].get(why, 0) + 1
        for name, why in refused.items():
            cell = table.setdefault(group_of(name), {}).setdefault(col, {"success": 0, "runs": 0, "failures": {}})
            cell["runs"] += seeds
            cell["failures"][why[:100]] = cell["failures"].get(why[:100], 0) + seeds
    return table


def format_table(table: dict[str, Any]) -> str:
    w = 12
    cols = [c for c in COLUMNS if any(c in row for row in table.values())]
    rows = [f"{'op':<10}" + "".join(f"{c:>{w}}" for c in cols), "-" * (10 + w * len(cols))]
    tot = {c: [0, 0] for c in cols}
    for g in sorted(table, key=lambda g: (g == "multi", g)):
        cells = []
        for c in cols:
            s = table[g].get(c, {"success": 0, "runs": 0})
            tot[c][0] += s["success"]
            tot[c][1] += s["runs"]
            cells.append(f"{s['success']}/{s['runs']}")
        rows.append(f"{g:<10}" + "".join(f"{x:>{w}}" for x in cells))
    rows += ["-" * (10 + w * len(cols)), f"{'total':<10}" + "".join(f"{f'{a}/{b}':>{w}}" for a, b in tot.values())]
    for g in sorted(table):
        for c in cols:
            for why, n in sorted(table[g].get(c, {}).get("failures", {}).items(), key=lambda x: -x[1]):
                rows.append(f"  {g} [{c}] {n}x {why}")
    return "\n".join(rows)


def _flow_alone_ops() -> frozenset[str]:
    return frozenset(k.split(".")[0] for k in _flow_alone().split(","))


def _previous(path: Path) -> dict[tuple, dict[str, Any]]:
    """The finished runs of an earlier results file of this benchmark, by regress's run key."""
    from bridgeact.runtime.regress import run_key

    doc = json.loads(path.read_text())
    done = {}
    for col, cfg in doc.get("columns", {}).items():
        for r in doc.get("runs", {}).get(col, []):
            if not r.get("shared") and r.get("scenario_file"):
                done[run_key(r["scenario_file"], r["seed"], cfg, None)] = r
    return done


def run_columns(planned: list, plans: dict[str, list], seeds: int, jobs: int,
                previous: dict | None, names: Sequence[str] = tuple(COLUMNS)) -> tuple[list, bool]:
    """→ (one report per column, interrupted). The flow-alone column differs from the default only in the
    parameters of `_flow_alone_ops()`: a scene whose plan has none of them is the default's run (the same
    configuration to the letter, so the same result), reported in both and marked `shared`."""
    from bridgeact.runtime.regress import compare

    def resolve(scn, planner):  # the steps `_plan_all` planned (regress's resolver signature)
        return plans[scn.name]

    names = list(names)
    cfgs = _configs(names)
    if "flow_alone" not in names:
        reports = compare(planned, seeds, jobs, cfgs, None, resolve, previous=previous)
        return reports, any(r.get("interrupted") for r in reports)
    fa = names.index("flow_alone")
    alone_ops = _flow_alone_ops()
    own = [scn for scn in planned if {st.op for st in plans[scn.name]} & alone_ops]
    rest = [c for i, c in enumerate(cfgs) if i != fa]
    reports = compare(planned, seeds, jobs, rest, None, resolve, previous=previous)
    interrupted = any(r.get("interrupted") for r in reports)
    fa_rep = {"results": []}
    if own and not interrupted:
        fa_rep = compare(own, seeds, jobs, [cfgs[fa]], None, resolve, previous=previous)[0]
        interrupted = bool(fa_rep.get("interrupted"))
    own_names = {scn.name for scn in own}
    default = reports[names.index("default")]
    fa_rep["results"] = list(fa_rep["results"]) + [
        {**r, "shared": "default"} for r in default["results"] if r["scenario"] not in own_names]
    reports.insert(fa, fa_rep)
    return reports, interrupted


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--split", required=True, choices=("train", "test"))
    ap.add_argument("--count", type=int, default=20, help="scenes per op (default 20)")
    ap.add_argument("--multi-count", type=int, default=30, help="multi tasks (default 30; 0: none)")
    ap.add_argument("--seed", type=int, default=0, help="generator seed")
    ap.add_argument("--ops", default="all", help="ops to generate (default all: the ten)")
    ap.add_argument("--seeds", type=int, default=1, help="run seeds per scene (default 1)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--columns", default="all", help=f"columns to run: all (default) or a comma list of {', '.join(COLUMNS)}")
    ap.add_argument("--scenes", default=None, help="keep the generated scenes in this folder (default: a temp one)")
    ap.add_argument("--json", default=None,
                    help="results file (default benchmarks/results/generated_<split>_<date>.json)")
    ap.add_argument("--resume", action="store_true",
                    help="take the runs already in --json (needs --scenes: run keys name the scene files)")
    a = ap.parse_args(argv)
    try:
        names = parse_columns(a.columns)
    except ValueError as e:
        ap.error(str(e))
    if a.resume and not (a.json and a.scenes):
        ap.error("--resume needs --json (the file to continue) and --scenes (the same scene folder)")
    from bridgeact.runtime.generate.cli import main as generate
    from bridgeact.runtime.regress import collect
    from bridgeact.runtime.scenario import load_scenario
    from bridgeact.runtime.provenance import git_commit

    tmp = None if a.scenes else tempfile.TemporaryDirectory(prefix="bridgeact_generated_")
    out = Path(a.scenes or tmp.name)
    def gen(ops: str, count: int) -> int:
        return generate(["--ops", ops, "--count", str(count), "--seed", str(a.seed), "--split", a.split,
                         "--out", str(out), "--quiet"])

    rc = gen(a.ops, a.count)
    if rc == 0 and a.multi_count > 0:
        rc = gen("multi", a.multi_count)
    if rc:
        return rc
    date = dt.date.today().isoformat()
    path = Path(a.json) if a.json else ROOT / "benchmarks" / "results" / f"generated_{a.split}_{date}.json"
    previous = _previous(path) if a.resume and path.exists() else None
    scns = [load_scenario(p) for p in collect([str(out)])]
    plans, refused = _plan_all(scns, None)
    planned = [scn for scn in scns if scn.name in plans]
    reports, interrupted = run_columns(planned, plans, a.seeds, a.jobs, previous, names)
    table = summarise(reports, refused, a.seeds, names)
    doc = {"benchmark": "generated", "date": date, "code": git_commit()[0] or "unknown",
           "command": " ".join(sys.argv),
           "generator": {"split": a.split, "seed": a.seed, "ops": a.ops, "count": a.count,
                         "multi_count": a.multi_count},
           "seeds": a.seeds, "columns": {c: cfg for c, cfg in zip(names, _configs(names))}, "table": table,
           "runs": {c: rep["results"] for c, rep in zip(names, reports)}, "planner_refused": refused,
           "interrupted": interrupted}
    path.parent.mkdir(parents=True, exist_ok=True)
    part = path.with_name(path.name + ".part")
    part.write_text(json.dumps(doc, indent=1) + "\n")
    part.replace(path)
    print(format_table(table))
    print(f"\nresults: {path}" + (" (interrupted: run again with --resume to finish)" if interrupted else ""))
    if tmp is not None:
        tmp.cleanup()
    return 130 if interrupted else 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    sys.exit(main())
