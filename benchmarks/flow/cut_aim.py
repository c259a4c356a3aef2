"""Where does the blade come down? The blade plane's offset from the fruit's centre in cut runs.

A diagnostic for comparing flow predictors on cut: success counts over 30 seeds move in steps of
3 %, the aim is continuous. It reads simulator poses through `RunOptions.on_tick` (privileged, a
measurement only; the policy under test never sees it):

    python benchmarks/flow/cut_aim.py --flow diffusion --flow per_op:cut=runs/c.safetensors \
        --scenario scenarios/cut_fruit.yaml --seeds 30 --jobs 2 --json out/cut_aim.json --png out/cut_aim.png

Per run: the signed distance of the fruit's centre from the blade plane (the blade link's y axis) at
the blade's deepest point inside the fruit's span, in cm (the simulator splits the fruit when it is
within 0.6 × the fruit's half width with the edge through 75 % of its height), the deepest edge
depth reached (fraction of the fruit's height), where along the blade the fruit's centre was then
(fraction of the blade's length from its heel) and whether the run succeeded.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))  # scenario_runs


def _aim_hook(state: dict[str, Any]):
    """on_tick(world, tick): follow the blade over the (uncut) fruit; keep the deepest sample."""
    from bridgeact.runtime.props import _blades, blade_over_fruit
    from bridgeact.runtime.shapes import link_frame

    def on_tick(world, tick: int) -> None:
        fruit = next((b for b in world.objects.values() if b.spec.type == "fruit"), None)
        if fruit is None or fruit.state.get("cut"):
            return
        if "blades" not in state:
            state["blades"] = _blades(world.cid)
        for kb, kl, blade_len in state["blades"]:
            local, half_w, in_span, depth = blade_over_fruit(fruit.body, world.cid, link_frame(kb, kl, world.cid),
                                                             blade_len)
            if not in_span:
                continue
            depth = float(depth)
            near = abs(local[1]) < 2.0 * half_w  # the blade over the fruit, not passing far beside it
            if near and depth > state.get("depth", -np.inf):
                state.update(depth=depth, offset_m=float(local[1]), half_w_m=float(half_w),
                             along=float(local[0]) / blade_len)

    return on_tick


def run_one(job: tuple[str, str, int, dict]) -> dict[str, Any]:
    from scenario_runs import run_with_hook

    scenario, flow, seed, params = job
    state: dict[str, Any] = {}
    r = run_with_hook(scenario, flow, seed, _aim_hook(state), params=params)
    off = state.get("offset_m")
    return {"flow": flow, "seed": seed, "success": bool(r["success"]),
            "offset_cm": None if off is None else round(100 * off, 2),
            "half_width_cm": None if off is None else round(100 * state["half_w_m"], 2),
            "depth": None if off is None else round(state["depth"], 3),
            "along": None if off is None else round(state["along"], 3),
            "failure": (r["failure"] or {}).get("reason")}


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    offs = np.array([r["offset_cm"] for r in rows if r["offset_cm"] is not None])
    ratio = np.array([abs(r["offset_cm"]) / r["half_width_cm"] for r in rows if r["offset_cm"] is not None])
    return {"runs": len(rows), "success": sum(r["success"] for r in rows),
            "median_offset_cm": round(float(np.median(offs)), 2) if len(offs) else None,
            "median_abs_offset_cm": round(float(np.median(np.abs(offs))), 2) if len(offs) else None,
            "within_split_band": int((ratio < 0.6).sum()), "blade_never_over_fruit": len(rows) - len(offs)}


def plot(rows: list[dict[str, Any]], flows: list[str], path: str) -> None:
    """One row of dots per flow: each run's offset in fruit half widths (the split band shaded); filled green
    = the fruit split, red ring = not."""
    import cv2

    from bridgeact.runtime.regress import _flow_label

    W, row_h, left, span = 900, 60, 300, 1.6  # x axis: offset / half width in [-span, span]
    img = np.full((40 + row_h * len(flows), W, 3), 255, np.uint8)
    x_of = lambda v: int(left + (np.clip(v, -span, span) + span) / (2 * span) * (W - left - 20))  # noqa: E731
    cv2.rectangle(img, (x_of(-0.6), 0), (x_of(0.6), img.shape[0] - 30), (230, 240, 230), -1)
    for v in (-1.0, 0.0, 1.0):
        cv2.line(img, (x_of(v), 0), (x_of(v), img.shape[0] - 30), (180, 180, 180), 1)
        cv2.putText(img, f"{v:+.0f}" if v else "0", (x_of(v) - 10, img.shape[0] - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1)
    cv2.putText(img, "blade offset / fruit half width", (8, img.shape[0] - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1)
    rng = np.random.default_rng(0)
    for i, f in enumerate(flows):
        y = 25 + i * row_h
        mine = [r for r in rows if r["flow"] == f]
        label = _flow_label(f)
        cv2.putText(img, f"{label[:30]} {sum(r['success'] for r in mine)}/{len(mine)}", (8, y + 5), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1)
        for r in mine:
            if r["offset_cm"] is None:
                continue
            c = (x_of(r["offset_cm"] / r["half_width_cm"]), y + int(rng.integers(-14, 15)))
            if r["success"]:
                cv2.circle(img, c, 5, (60, 160, 60), -1)
            else:
                cv2.circle(img, c, 5, (40, 40, 210), 2)
    cv2.imwrite(path, img)


def main(argv: list[str] | None = None) -> int:
    from scenario_runs import parser, report, run_all, step_params

    ap = parser(__doc__.splitlines()[0], str(ROOT / "scenarios" / "cut_fruit.yaml"),
                "draw every run's offset (one row per flow)")
    args = ap.parse_args(argv)
    if args.from_json:
        plot(json.loads(Path(args.from_json).read_text())["runs"], args.flow, args.png)
        return 0
    params = step_params(args.param)
    jobs = [(args.scenario, f, s, params) for f in args.flow for s in range(args.first_seed, args.first_seed + args.seeds)]
    rows = run_all(run_one, jobs, args.jobs, "cut aim")
    report(args, rows, summarise, lambda: plot(rows, args.flow, args.png))
    return 0


if __name__ == "__main__":
    sys.exit(main())
