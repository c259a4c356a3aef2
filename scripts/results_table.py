"""The README's results table, generated from one `bridgeact regress --json` report, never typed by hand.

    python scripts/results_table.py benchmarks/results/ten_ops_2026-12-18.json   # rewrite README.md's table
    python scripts/results_table.py --check                                        # exit 1 if README.md is stale
    python scripts/results_table.py benchmarks/results/all_scenarios_2026-12-18.json --readme docs/runtime.md

The report is the regress JSON of docs/contracts.md (`results`, `summary`, `options`, and `compare`: one
report per `--also` configuration). The table has one row per scenario (named by its plan's last op), one
column per configuration (titled from its `options`), cells `success/runs`, and a total row. It replaces
whatever lies between the `<!-- results:begin -->` and `<!-- results:end -->` lines of the README; the block
names its source file, so `--check` without a JSON argument re-renders from the same file and compares.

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
BEGIN, END = "<!-- results:begin -->", "<!-- results:end -->"
DEFAULTS = {"policy": "affordance", "grounder": "rgbd", "flow": "diffusion", "embodiment": "franka", "param": ""}
SOURCE_RE = re.compile(r"^Source: `([^`]+)`", re.M)


class BadInput(Exception):
    """One paragraph for stderr; exit 2."""


def load_report(path: Path) -> dict[str, Any]:
    try:
        report = json.loads(path.read_text())
    except FileNotFoundError:
        raise BadInput(f"{path}: no such file. Pass the regress JSON the table is made from "
                       "(`bridgeact regress ... --json OUT.json`).") from None
    except json.JSONDecodeError as e:
        raise BadInput(f"{path}: is not JSON ({e.msg}, line {e.lineno}). Pass a `bridgeact regress --json` report.") from None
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
    extras = [f"`--param {p}`" for p in o["param"].split(",") if p]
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


def render(report: dict[str, Any], source: str) -> str:
    """The markdown block between the markers (markers excluded)."""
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


def splice(readme: str, block: str, readme_path: Path) -> str:
    if readme.count(BEGIN) != 1 or readme.count(END) != 1 or readme.index(BEGIN) > readme.index(END):
        raise BadInput(f"{readme_path}: needs one `{BEGIN}` line and, after it, one `{END}` line around the results "
                       "table. Add them where the table goes.")
    a = readme.index(BEGIN) + len(BEGIN)
    b = readme.index(END)
    return readme[:a] + "\n" + block + "\n" + readme[b:]


def current_source(readme: str, readme_path: Path) -> str:
    block = readme[readme.find(BEGIN):readme.find(END)] if BEGIN in readme else ""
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
    a = ap.parse_args(argv)
    readme_path = Path(a.readme)
    try:
        readme = readme_path.read_text()
        # a JSON argument is a path from here; the block's source is a path from the markdown file's folder
        path = Path(a.json) if a.json else readme_path.parent / current_source(readme, readme_path)
        report = load_report(path)
        shown = Path(os.path.relpath(path.resolve(), readme_path.parent.resolve())).as_posix()
        new = splice(readme, render(report, shown), readme_path)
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
