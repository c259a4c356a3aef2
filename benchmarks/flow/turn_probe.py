"""Does the flow turn the held tool as the task needs — in the loop, and does it read the turn from geometry?

Two measures for hang_on (issue 6), whose mug must be turned so the handle lies across the peg:

1. **In the loop** (`--flow`, repeatable): hang_mug runs with the affordance policy; at every hang_on
   prediction, the predicted turn of the tool rows about the vertical (Kabsch, first → last frame of the
   prediction the robot executes) against the turn the scripted demonstrator would make from that
   state (`runtime.props_state.handle_turn_to_peg`: simulator poses, a measurement the policy never
   sees). Per flow: predictions, correlation and slope of predicted on needed, |predicted| median, and
   of the predictions where > 10° is needed how many turn the right way. `--save` keeps every query.
   `--demonstrator CKPT` asks the same on the scripted demonstrator's own states (`--policy scripted`,
   the Franka): every 10 ticks while it carries the mug, the query PredictFlow would build (mug and
   hook grounded by the `rgbd` grounder in the runtime camera, finger pads appended, the robot's own
   pixels out) predicted by CKPT, against the turn the demonstrator makes in the next 1.5 s.
2. **From geometry** (`--checkpoint`, repeatable, with `--data` clips and/or `--queries` saved by 1):
   each query predicted as is and with the tool rows (and the scene points on the tool) turned
   +`--rotate-deg` about the vertical through their centroid (`flow.augment.turn_tool`). A model that
   reads the turn from how the tool sits against the target changes its prediction by −rotate-deg.

    python benchmarks/flow/turn_probe.py --flow diffusion --seeds 10 --jobs 2 --save out/loop.pkl \\
        --checkpoint specialist=flow/weights/hang_on_specialist.safetensors --data data/h11/ds --json out/turn_probe.json
"""
from __future__ import annotations

import argparse
import json
import pickle
import sys
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))  # scenario_runs


def yaw_deg(flow: np.ndarray, nt: int) -> float:
    """The turn about the vertical (degrees, + counter-clockwise) of the tool rows flow[:nt] (Nt, T, 3)."""
    from bridgeact.flow.dataset import tool_rotation
    from tool_turn import yaw_deg as rotation_yaw_deg

    return rotation_yaw_deg(tool_rotation(flow[:nt]))


def run_one(job: tuple) -> dict[str, Any]:
    """One hang_mug run; every hang_on prediction's query, predicted and needed turn."""
    import bridgeact.skills.behaviours as B
    from bridgeact.runtime.props_state import handle_turn_to_peg
    from scenario_runs import run_with_hook

    scenario, flow, seed = job
    world: dict[str, Any] = {}
    recs: list[dict[str, Any]] = []
    orig = B.PredictFlow.predict

    def predict(self):
        real = self.ctx.flow

        class Recording:  # the step's predictor, recording what it is asked and answers
            def __getattr__(self, k: str) -> Any:
                return getattr(real, k)

            def predict(self, q, seed: int = 0) -> np.ndarray:
                f = real.predict(q, seed=seed)
                w = world.get("w")
                if q.op == "hang_on" and w is not None:
                    mug = next(o for o, b in w.objects.items() if b.spec.type == "mug")
                    hook = next(o for o, b in w.objects.items() if b.spec.type == "hook")
                    recs.append({"t": round(w.sim_time, 2), "seed": seed,
                                 "needed_deg": float(np.degrees(handle_turn_to_peg(w, mug, hook))),
                                 "pred_deg": yaw_deg(f, len(q.tool)), "lifted": bool(w.object_aabb(mug)[0][2] > 0.01),
                                 "query": {"scene": q.scene, "tool": q.tool, "target": q.target, "text": q.text,
                                           "op": q.op, "params": dict(q.params), "context": dict(q.context)}})
                return f

        self.ctx.flow = Recording()
        try:
            return orig(self)
        finally:
            self.ctx.flow = real

    B.PredictFlow.predict = predict
    try:
        r = run_with_hook(scenario, flow, seed, lambda w, tick: world.__setitem__("w", w))
    finally:
        B.PredictFlow.predict = orig
    return {"flow": flow, "seed": seed, "success": bool(r["success"]), "recs": recs}


def demonstrator_one(job: tuple) -> dict[str, Any]:
    """One scripted hang_mug run; the runtime's query on its states every 10 ticks, predicted by a checkpoint."""
    import torch
    from scipy.spatial.transform import Rotation

    from bridgeact.flow.base import FlowQuery, task_text
    from bridgeact.flow.model.predictor import DiffusionFlow
    from bridgeact.grounding.base import make_grounder
    from bridgeact.runtime.interface import RobotInterface
    from bridgeact.runtime.props_state import handle_turn_to_peg
    from scenario_runs import run_with_hook
    from bridgeact.skills.behaviours import interaction_scene, sample_queries

    scenario, checkpoint, seed = job
    torch.set_num_threads(1)
    pred, grounder = DiffusionFlow(checkpoint=checkpoint, num_threads=1), make_grounder("rgbd")
    recs: list[dict[str, Any]] = []
    yaws: list[tuple[float, float]] = []

    def on_tick(w, tick: int) -> None:
        mug = next(o for o, b in w.objects.items() if b.spec.type == "mug")
        hook = next(o for o, b in w.objects.items() if b.spec.type == "hook")
        yaws.append((w.sim_time, float(Rotation.from_matrix(w.object_pose(mug)[:3, :3]).as_euler("xyz")[2])))
        if tick % 10 or w.object_aabb(mug)[0][2] < 0.01 or not w.in_gripper(mug):
            return
        robot = RobotInterface(w)
        obs = robot.observe()
        text = {o: f"{w.objects[o].spec.color_name or ''} {w.objects[o].spec.type}".strip() for o in (mug, hook)}
        try:
            tool, target = (grounder.ground(obs, o, text[o]).points for o in (mug, hook))
        except Exception:  # noqa: BLE001 - a view the grounder cannot read is skipped, as a missed frame
            return
        tq, gq = sample_queries(tool, target, 128, np.random.default_rng(seed + tick))  # as PredictFlow does
        scene = interaction_scene(obs, robot, tq, gq, 2048, seed + tick)
        q = FlowQuery(scene=scene, tool=tq, target=gq, text=task_text("hang_on", text[mug], text[hook]), op="hang_on",
                      context={"target_points": target})
        recs.append({"t": w.sim_time, "needed_deg": float(np.degrees(handle_turn_to_peg(w, mug, hook))),
                     "pred_deg": yaw_deg(pred.predict(q, seed=seed + tick), len(tq))})

    r = run_with_hook(scenario, "keypoint", seed, on_tick, policy="scripted")
    ts, ys = np.array([y[0] for y in yaws]), np.unwrap([y[1] for y in yaws])
    for x in recs:  # the demonstrator's own turn over the next 1.5 s (a clip's span)
        i0, i1 = np.searchsorted(ts, x["t"]), min(np.searchsorted(ts, x["t"] + 1.5), len(ts) - 1)
        x["demo_deg"] = float(np.degrees(ys[i1] - ys[i0]))
    return {"seed": seed, "success": bool(r["success"]), "recs": recs}


def demonstrator_summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    recs = [x for r in rows for x in r["recs"]]
    demo, pred = np.array([x["demo_deg"] for x in recs]), np.array([x["pred_deg"] for x in recs])
    big = np.abs(demo) > 10.0
    return {"predictions": len(recs), "demonstrator_success": sum(r["success"] for r in rows),
            "turning_over_10": int(big.sum()), "right_way": int((np.sign(pred[big]) == np.sign(demo[big])).sum()),
            "within_half": int((np.abs(pred[big] - demo[big]) < 0.5 * np.abs(demo[big])).sum()),
            "pred_abs_median_deg": round(float(np.median(np.abs(pred[big]))), 1) if big.any() else None,
            "demo_abs_median_deg": round(float(np.median(np.abs(demo[big]))), 1) if big.any() else None}


def loop_summary(recs: list[dict[str, Any]]) -> dict[str, Any]:
    lifted = [r for r in recs if r["lifted"]]
    if len(lifted) < 3:
        return {"predictions": len(lifted)}
    need = np.array([r["needed_deg"] for r in lifted])
    pred = np.array([r["pred_deg"] for r in lifted])
    big = np.abs(need) > 10.0
    return {"predictions": len(lifted), "corr": round(float(np.corrcoef(need, pred)[0, 1]), 2),
            "slope": round(float(np.polyfit(need, pred, 1)[0]), 3),
            "pred_abs_median_deg": round(float(np.median(np.abs(pred))), 1),
            "needed_abs_median_deg": round(float(np.median(np.abs(need))), 1),
            "needing_over_10": int(big.sum()), "right_way": int((np.sign(pred[big]) == np.sign(need[big])).sum())}


def rotate_probe(predictor, queries: list[tuple[Any, int]], deg: float) -> dict[str, Any]:
    """Predicted turn with and without the tool turned by `deg` → the change's median and IQR."""
    from bridgeact.flow.base import FlowQuery
    from bridgeact.flow.augment import turn_tool

    d = []
    for q, seed in queries:
        nt = len(q.tool)
        base = yaw_deg(predictor.predict(q, seed=seed), nt)
        roles = np.r_[np.zeros(nt, int), np.ones(len(q.target), int)]
        scene, rows = turn_tool(q.scene, q.queries[:, None], roles, deg)
        qt = FlowQuery(scene=scene, tool=rows[:nt, 0], target=q.target, text=q.text, op=q.op, params=q.params,
                       context=q.context)
        d.append(yaw_deg(predictor.predict(qt, seed=seed), nt) - base)
    d = np.array(d)
    return {"n": len(d), "rotate_deg": deg, "change_median_deg": round(float(np.median(d)), 1),
            "change_iqr_deg": [round(float(np.percentile(d, 25)), 1), round(float(np.percentile(d, 75)), 1)],
            "followed": round(float(np.median(d) / -deg), 2)}


def plot(points: dict[str, list[list[float]]], path: str) -> None:
    """Predicted against needed turn (degrees), one panel per set: the diagonal is a flow that turns as the
    demonstrator would, the horizontal line one that never turns."""
    import cv2

    S, M = 300, 36  # panel size, margin (px); ±90° over S − 2M px
    panels = []
    for name, pts in points.items():
        img = np.full((S + 24, S, 3), 255, np.uint8)
        px = lambda d: int(round(S / 2 + np.clip(d, -90, 90) * (S / 2 - M) / 90))  # noqa: E731
        cv2.rectangle(img, (px(-90), px(-90)), (px(90), px(90)), (200, 200, 200), 1)
        cv2.line(img, (px(-90), px(0)), (px(90), px(0)), (200, 200, 200), 1)
        cv2.line(img, (px(-90), S - px(-90)), (px(90), S - px(90)), (120, 200, 120), 1)
        for need, pred in pts:
            cv2.circle(img, (px(need), S - px(pred)), 3, (40, 90, 220), -1, cv2.LINE_AA)
        cv2.putText(img, name[:34], (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 0), 1, cv2.LINE_AA)
        cv2.putText(img, "needed turn (deg) ->", (M, S - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (80, 80, 80), 1, cv2.LINE_AA)
        cv2.putText(img, "predicted: vertical; green: as demonstrated", (6, S + 16), cv2.FONT_HERSHEY_SIMPLEX, 0.36,
                    (80, 80, 80), 1, cv2.LINE_AA)
        panels.append(img)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(path, np.concatenate(panels, axis=1))


def clip_queries(data: str, split: str, n: int) -> list[tuple[Any, int]]:
    from bridgeact.flow.dataset import FlowDataset, float32_sample
    from bridgeact.flow.model.evaluate import to_query

    ds = FlowDataset(data, split)
    idx = np.flatnonzero(np.array(ds.ops()) == "hang_on")
    idx = np.random.default_rng(0).permutation(idx)[:n]
    return [(to_query(float32_sample(ds[int(i)])), int(i)) for i in idx]


def saved_queries(rows: list[dict[str, Any]], n: int) -> list[tuple[Any, int]]:
    from bridgeact.flow.base import FlowQuery

    out = [(FlowQuery(**r["query"]), r["seed"]) for row in rows for r in row["recs"] if r["lifted"]]
    return [out[i] for i in np.random.default_rng(0).permutation(len(out))[:n]]


def main(argv: list[str] | None = None) -> int:
    from scenario_runs import run_all

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "hang_mug.yaml"))
    ap.add_argument("--flow", action="append", default=[], help="flow spec for the loop measure (repeatable)")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--save", help="pickle every loop query (for --queries)")
    ap.add_argument("--demonstrator", action="append", default=[], metavar="NAME=PATH",
                    help="checkpoint asked on the scripted demonstrator's states (repeatable)")
    ap.add_argument("--checkpoint", action="append", default=[], metavar="NAME=PATH", help="for the rotation probe")
    ap.add_argument("--data", help="dataset whose hang_on clips the rotation probe uses")
    ap.add_argument("--split", default="test")
    ap.add_argument("--queries", help="loop queries saved by --save (default: this run's, if any)")
    ap.add_argument("--n", type=int, default=40, help="queries per rotation probe")
    ap.add_argument("--rotate-deg", type=float, default=30.0)
    ap.add_argument("--json")
    ap.add_argument("--png", help="predicted against needed turn, one panel per loop flow / demonstrator checkpoint")
    ap.add_argument("--from-json", help="redraw --png from an earlier --json, running nothing")
    a = ap.parse_args(argv)
    if a.from_json:
        plot(json.loads(Path(a.from_json).read_text())["points"], a.png)
        return 0
    out: dict[str, Any] = {"scenario": a.scenario, "loop": {}, "rotate": {}}
    rows: list[dict[str, Any]] = []
    if a.flow:
        rows = run_all(run_one, [(a.scenario, f, s) for f in a.flow for s in range(a.seeds)], a.jobs, "turn probe")
        for f in a.flow:
            mine = [r for r in rows if r["flow"] == f]
            recs = [x for r in mine for x in r["recs"]]
            out["loop"][f] = {**loop_summary(recs), "success": sum(r["success"] for r in mine), "runs": len(mine)}
            out.setdefault("points", {})[f"loop: {f}"] = [[round(x["needed_deg"], 1), round(x["pred_deg"], 1)]
                                                           for x in recs if x["lifted"]]
            print(f"loop  {f}: {json.dumps(out['loop'][f])}")
        if a.save:
            with open(a.save, "wb") as fh:
                pickle.dump(rows, fh)
    for name, path in (d.split("=", 1) for d in a.demonstrator):
        dem = run_all(demonstrator_one, [(a.scenario, path, s) for s in range(a.seeds)], a.jobs, f"demonstrator {name}")
        out.setdefault("demonstrator", {})[name] = demonstrator_summary(dem)
        out.setdefault("points", {})[f"demonstrator states: {name}"] = [
            [round(x["demo_deg"], 1), round(x["pred_deg"], 1)] for r in dem for x in r["recs"]]
        print(f"demonstrator states, {name}: {json.dumps(out['demonstrator'][name])}")
    if a.queries:
        with open(a.queries, "rb") as fh:
            rows = pickle.load(fh)
    sets = {}
    if a.data:
        sets[f"clips:{a.data}:{a.split}"] = clip_queries(a.data, a.split, a.n)
    if rows:
        sets["loop queries"] = saved_queries(rows, a.n)
    if a.checkpoint and sets:
        import torch

        from bridgeact.flow.model.predictor import DiffusionFlow

        torch.set_num_threads(2)
        for name, path in (c.split("=", 1) for c in a.checkpoint):
            pred = DiffusionFlow(checkpoint=path, num_threads=2)
            for sname, qs in sets.items():
                res = rotate_probe(pred, qs, a.rotate_deg)
                out["rotate"].setdefault(name, {})[sname] = res
                print(f"rotate {name} on {sname}: {json.dumps(res)}")
    if a.json:
        Path(a.json).parent.mkdir(parents=True, exist_ok=True)
        Path(a.json).write_text(json.dumps(out, indent=1))
    if a.png and out.get("points"):
        plot(out["points"], a.png)
    return 0


if __name__ == "__main__":
    sys.exit(main())
