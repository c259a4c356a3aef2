"""Where the data engine's gripper proxy sits when a press happens, per camera view.

In a clip where the button goes down (≥ 4 mm), the hand touches it, so the proxy pads' lowest point
should be near the button's top. Prints, per view, the median height of the pads' lowest point above
the button top at its lowest over the clip, and how often it stays > 3 cm above (a proxy built from
hand surface the camera sees, not from the fingertip that presses).

    python benchmarks/data/proxy_contact.py data/grow/ds_200 data/grow/ds_500 ... [--json OUT]
"""
from __future__ import annotations

import argparse
import collections
import glob
import json
from pathlib import Path

import numpy as np


def press_offsets(shard: str) -> list[tuple[str, float]]:
    z = np.load(shard, allow_pickle=True)
    out = []
    for i in np.nonzero(z["op"] == "press")[0]:
        nt = int(z["tool_off"][i + 1] - z["tool_off"][i])
        flow = z["flow"][z["flow_off"][i]:z["flow_off"][i + 1]]  # (Nq, T, 3), tool rows first
        tool, target = flow[:nt], flow[nt:]
        if (target[:, 0, 2] - target[:, :, 2].min(1)).max() < 0.004:  # the button does not go down
            continue
        top = float(np.percentile(z["target"][z["target_off"][i]:z["target_off"][i + 1], 2], 95))
        low = min(float(np.percentile(tool[:, t, 2], 5)) for t in range(flow.shape[1])) - top
        out.append((str(z["episode"][i]).rsplit("_", 1)[1], low))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("datasets", nargs="+")
    ap.add_argument("--json")
    a = ap.parse_args()
    by_view: dict[str, list[float]] = collections.defaultdict(list)
    for d in a.datasets:
        for shard in sorted(glob.glob(str(Path(d) / "shard_*.npz"))):
            for view, low in press_offsets(shard):
                by_view[view].append(low)
    report = {}
    for view in sorted(by_view):
        v = np.array(by_view[view]) * 100
        report[view] = {"clips": len(v), "median_cm": round(float(np.median(v)), 2),
                        "above_3cm": round(float(np.mean(v > 3)), 3)}
        print(f"{view:8s} {len(v):4d} press clips: pads' lowest point {report[view]['median_cm']:5.1f} cm above "
              f"the button top (median), > 3 cm in {100 * report[view]['above_3cm']:.0f} %")
    if a.json:
        Path(a.json).write_text(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
