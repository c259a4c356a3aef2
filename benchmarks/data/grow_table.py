"""Per-chunk table of a grown data set: record and build wall times, episodes, clips (from the
`record_SEED.json` / `build_SEED.json` files `scripts/grow_dataset.sh` writes), and the totals.

    python benchmarks/data/grow_table.py data/grow [--json OUT]
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("grow_dir")
    ap.add_argument("--json")
    a = ap.parse_args()
    root = Path(a.grow_dir)
    rows, tot = [], {"demos": 0, "episodes": 0, "record_s": 0.0, "build_s": 0.0, "clips": 0}
    for b in sorted(root.glob("build_*.json"), key=lambda p: int(p.stem.split("_")[1])):
        seed = b.stem.split("_")[1]
        if not (root / f"ds_{seed}" / "manifest.json").exists():
            continue  # a build in progress
        build = json.loads(b.read_text())
        rec_path = root / f"record_{seed}.json"
        rec = json.loads(rec_path.read_text()) if rec_path.exists() and rec_path.stat().st_size else {}
        if not rec and (root / f"ep_{seed}" / f"record_summary_{seed}.json").exists():  # recorded by an earlier run
            demos = json.loads((root / f"ep_{seed}" / f"record_summary_{seed}.json").read_text())["demos"]
            rec = {"succeeded": sum(d["success"] for d in demos), "attempted": len(demos),
                   "wall_s": sum(d["wall_s"] for d in demos)}
        row = {"seed": int(seed), "demos": rec.get("succeeded"), "attempted": rec.get("attempted"),
               "episodes": build["episodes"], "record_s": rec.get("wall_s"), "build_s": build["wall_s"],
               "build_per_episode_s": build["wall_per_episode_s"], "clips": build["n"]}
        rows.append(row)
        for k in tot:
            tot[k] += row[k] or 0
    print("| chunk (seed) | demos | episodes | record | build | s / episode (build) | clips |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        rec = f"{r['record_s']:.0f} s" if r["record_s"] else "–"
        demos = f"{r['demos']}/{r['attempted']}" if r["demos"] is not None else "–"
        print(f"| {r['seed']} | {demos} | {r['episodes']} | {rec} | {r['build_s']:.0f} s | "
              f"{r['build_per_episode_s']:.1f} | {r['clips']} |")
    ep = max(tot["episodes"], 1)
    print(f"| **{len(rows)} chunks** | {tot['demos']} | {tot['episodes']} | {tot['record_s'] / 3600:.2f} h | "
          f"{tot['build_s'] / 3600:.2f} h | {tot['build_s'] / ep:.1f} | **{tot['clips']}** |")
    print(f"per episode: record {tot['record_s'] / ep:.1f} s + build {tot['build_s'] / ep:.1f} s; "
          f"per clip {(tot['record_s'] + tot['build_s']) / max(tot['clips'], 1):.2f} s of one core")
    if a.json:
        Path(a.json).write_text(json.dumps({"chunks": rows, "total": tot}, indent=1))


if __name__ == "__main__":
    main()
