"""The README's results table, generated from one `bridgeact regress --json` report, never typed by hand.

    python scripts/results_table.py benchmarks/results/ten_ops_2026-12-18.json   # rewrite README.md's table
    python scripts/results_table.py --check                                        # exit 1 if README.md is stale
    python scripts/results_table.py benchmarks/results/all_scenarios_2026-12-18.json --readme docs/runtime.md
    python scripts/results_table.py benchmarks/results/generated_test_2026-12-18.json --block generated

The report is the regress JSON of docs/contracts.md (`results`, `summary`, `options`, and `compare`: one
report per `--also` configuration). The table has one row per scenario (named by its plan's last op), one
column per configuration (titled from its `options`), cells `success/runs`, and a total row. It replaces
whatever lies between the `<!-- results:begin -->` and `<!-- results:end -->` lines of the README (`--block
NAME`: the `<!-- NAME:begin -->` … `<!-- NAME:end -->` lines; a generated-benchmark JSON of
benchmarks/generated.py renders as one row per op, one column per configuration); the block names its source file, so `--check` without a JSON argument re-renders from the same file and compares.

Exit codes: 0 written / up to date, 1 stale (`--check`), 2 bad input (the message names the file and the fix).
"""
from __future__ import annotations

import argparse
import json
import os
import re
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
DEFAULTS = {"policy": "affordance", "grounder": "rgbd", "flow": "diffusion", "embodiment": "franka", "param": ""}
SOURCE_RE = re.compile(r"^Source: `([^`]+)`", re.M)


class BadInput(Exception):
    """One paragraph for stderr; exit 2."""


def markers(block: str) -> tuple[str, str]:
    if not re.fullmatch(r"[a-z][a-z0-9-]*", block):
        raise BadInput(f"--block: `{block}` must be lower-case letters, digits and dashes, e.g. --block generated")
    return f"<!-- {block}:begin -->", f"<!-- {block}:end -->"


BEGIN, END = markers("results")  # the default block (--block results)


GENERATED_COLUMNS = {"default": "default", "flow_alone": "learned flow alone", "keypoint": "keypoint flow (baseline)",
                     "scripted": "scripted demonstrator (privileged)", "oracle": "oracle grounder (privileged)",
                     "learned": "learned grounder"}


def load_report(path: Path) -> dict[str, Any]:
    try:
        report = json.loads(path.read_text())
    except FileNotFoundError:
        raise BadInput(f"{path}: no such file. Pass the regress JSON the table is made from "
                       "(`bridgeact regress ... --json OUT.json`).") from None
    except json.JSONDecodeError as e:
        raise BadInput(f"{path}: is not JSON ({e.msg}, line {e.lineno}). Pass a `bridgeact regress --json` report.") from None
    if isinstance(report, dict) and report.get("benchmark") == "generated":
        if not isinstance(report.get("table"), dict) or not isinstance(report.get("generator"), dict):
            raise BadInput(f"{path}: a generated-benchmark file without `table` and `generator`. Pass the JSON "
                           "benchmarks/generated.py wrote.")
        return report
    for i, r in enumerate([report] + list(report.get("compare", []))):
        where = "the report" if i == 0 else f"compare[{i - 1}]"
        if not isinstance(r, dict) or not isinstance(r.get("summary"), dict) or not isinstance(r.get("options"), dict):
            raise BadInput(f"{path}: {where} has no `summary` and `options` mappings. Pass a `bridgeact regress "
                           "--json` report (docs/contracts.md, regress JSON).")
    return report


def column_title(options: dict[str, Any]) -> str:
    """A configuration's name from its options: what it runs, and how it differs from the defaults."""
    o = {k: str(options.get(k) or v) for k, v in DEFAULTS.items()}
    o["param"] = str(options.get("param") or "")
    if o["policy"] == "scripted":
        title = "scripted demonstrator (privileged)"
    elif o["policy"] != "affordance":
        title = f"policy `{o['policy']}`"
    elif o["flow"] == "diffusion":
        title = "learned flow"
    elif o["flow"] == "keypoint":
        title = "keypoint flow (baseline)"
    else:
        name, sep, opts = o["flow"].partition(":")
        title = f"flow `{Path(name).name}{sep}{opts}`"  # a checkpoint path: its file name
    params = [p for p in o["param"].split(",") if p]
    if len(params) > 2 and all(p.endswith("=flow") for p in params):  # the flow alone: every aim off
        extras = [f"every aim off ({len(params)} × `--param OP.NAME=flow`)"]
    else:
        extras = [f"`--param {p}`" for p in params]
    extras += [f"`--{k} {o[k]}`" for k in ("grounder", "embodiment") if o[k] != DEFAULTS[k]]
    if o == DEFAULTS:
        extras.append("the default")
    return title + (", " + ", ".join(extras) if extras else "")


def scenario_ops(report: dict[str, Any]) -> dict[str, str]:
    """scenario → the op of its plan's last step (from the runs), where the report has the runs."""
    ops: dict[str, str] = {}
    for r in report.get("results", []):
        steps = (r.get("plan") or {}).get("steps") or []
        if steps and r.get("scenario") not in ops:
            ops[r["scenario"]] = steps[-1]["op"]
    return ops


def _seeds(options: dict[str, Any]) -> str:
    first, n = int(options.get("first_seed", 0)), int(options.get("seeds", 0))
    return f"seeds {first}–{first + n - 1}" if n > 1 else f"seed {first}"


def render_generated(report: dict[str, Any], source: str) -> str:
    """The generated-benchmark table (benchmarks/generated.py): one row per op and `multi`, one column per
    configuration, cells `success/runs`, a total row."""
    table, cols = report["table"], [c for c in GENERATED_COLUMNS if c in report.get("columns", GENERATED_COLUMNS)]
    lines = ["| op | " + " | ".join(GENERATED_COLUMNS[c] for c in cols) + " |", "|" + "---|" * (len(cols) + 1)]
    totals = {c: [0, 0] for c in cols}
    for op in sorted(table, key=lambda g: (g == "multi", g)):
        cells = []
        for c in cols:
            cell = table[op].get(c, {"success": 0, "runs": 0})
            totals[c][0] += int(cell["success"])
            totals[c][1] += int(cell["runs"])
            cells.append(f"{cell['success']}/{cell['runs']}")
        lines.append(f"| {op} | " + " | ".join(cells) + " |")
    lines.append("| **total** | " + " | ".join(f"**{a}/{b}**" for a, b in totals.values()) + " |")
    g = report["generator"]
    lines += ["", f"Source: `{source}` (generated `{g['split']}` split, generator seed {g['seed']}, {g['count']} scenes "
              f"per op, {g.get('multi_count', 0)} multi; run seeds {report.get('seeds', 1)}; generated by "
              "`python scripts/results_table.py`)."]
    return "\n".join(lines)


def render(report: dict[str, Any], source: str) -> str:
    """The markdown block between the markers (markers excluded)."""
    if report.get("benchmark") == "generated":
        return render_generated(report, source)
    reports = [report] + list(report.get("compare", []))
    ops = scenario_ops(report)
    head = ["op (scenario)"] + [column_title(r["options"]) for r in reports]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    totals = [[0, 0] for _ in reports]
    for name in report["summary"]:
        cells = []
        for k, r in enumerate(reports):
            s = r["summary"].get(name, {"success": 0, "runs": 0})
            totals[k][0] += int(s["success"])
            totals[k][1] += int(s["runs"])
            cells.append(f"{s['success']}/{s['runs']}")
        row = f"{ops[name]} ({name})" if name in ops else name
        lines.append("| " + " | ".join([row] + cells) + " |")
    lines.append("| **total** | " + " | ".join(f"**{a}/{b}**" for a, b in totals) + " |")
    lines += ["", f"Source: `{source}` ({_seeds(report['options'])}; generated by `python scripts/results_table.py`)."]
    return "\n".join(lines)


def splice(readme: str, block: str, readme_path: Path, name: str = "results") -> str:
    begin, end = markers(name)
    if readme.count(begin) != 1 or readme.count(end) != 1 or readme.index(begin) > readme.index(end):
        raise BadInput(f"{readme_path}: needs one `{begin}` line and, after it, one `{end}` line around the results "
                       "table. Add them where the table goes.")
    a = readme.index(begin) + len(begin)
    b = readme.index(end)
    return readme[:a] + "\n" + block + "\n" + readme[b:]


def current_source(readme: str, readme_path: Path, name: str = "results") -> str:
    begin, end = markers(name)
    block = readme[readme.find(begin):readme.find(end)] if begin in readme else ""
    m = SOURCE_RE.search(block)
    if not m:
        raise BadInput(f"{readme_path}: the results block names no source (`Source: `FILE``). Pass the regress JSON: "
                       "python scripts/results_table.py FILE.json")
    return m.group(1)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("json", nargs="?", help="regress JSON (default: the source the README's block names)")
    ap.add_argument("--readme", default=str(ROOT / "README.md"))
    ap.add_argument("--check", action="store_true", help="exit 1 if the README's table differs from the JSON's")
    ap.add_argument("--block", default="results",
                    help="which table: the lines <!-- BLOCK:begin --> … <!-- BLOCK:end --> (default results)")
    a = ap.parse_args(argv)
    readme_path = Path(a.readme)
    try:
        readme = readme_path.read_text()
        # a JSON argument is a path from here; the block's source is a path from the markdown file's folder
        path = Path(a.json) if a.json else readme_path.parent / current_source(readme, readme_path, a.block)
        report = load_report(path)
        shown = Path(os.path.relpath(path.resolve(), readme_path.parent.resolve())).as_posix()
        new = splice(readme, render(report, shown), readme_path, a.block)
    except BadInput as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except FileNotFoundError:
        print(f"error: {readme_path}: no such file. Pass --readme PATH.", file=sys.stderr)
        return 2
    if a.check:
        if new != readme:
            print(f"{readme_path}: the results table is stale against {shown}; run python scripts/results_table.py "
                  f"{shown}", file=sys.stderr)
            return 1
        return 0
    if new != readme:
        readme_path.write_text(new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
