"""Markdown table from benchmarks/planner/results/<planner>-<set>.json (run.py --json).

    python benchmarks/planner/report.py [planner ...]
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

RES = Path(__file__).resolve().parent / "results"
SETS = ("cases", "heldout", "heldout2")


def cell(planner: str, s: str) -> tuple[str, str]:
    f = RES / f"{planner}-{s}.json"
    if not f.exists():
        return "—", "—"
    m = json.loads(f.read_text())["summary"]
    ref = sum(1 for r in json.loads(f.read_text())["rows"] if r["expected"] == "REFUSE")
    acc = (f"{m['accuracy']:.1%} ({m['plan_accuracy']:.1%} · {round(m['refusal_recall'] * ref)}/{ref}"
           f"{' · ' + str(m['false_refusals']) + ' false' if m['false_refusals'] else ''})")
    lat = f"{m['cold_s']:.2g} s · {m['warm_mean_s']:.2g} s · {m['warm_p95_s']:.2g} s"
    return acc, lat


def main(argv: list[str]) -> int:
    names = argv or sorted({f.stem.rsplit("-", 1)[0] for f in RES.glob("*-*.json")})
    head = "| planner | " + " | ".join(f"`{s}.yaml` exact (plans · refusals) | cold · warm mean · p95"
                                       for s in SETS) + " |"
    print(head)
    print("|" + "---|" * (1 + 2 * len(SETS)))
    for n in names:
        cells = [c for s in SETS for c in cell(n, s)]
        print(f"| `{n}` | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
