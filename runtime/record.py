"""Demonstration recorder: simulated "human" videos for the data engine (paper §III-A).

`record(...)` runs demonstrations of the requested ops on randomised scenes and
object instances and writes each as RGB-D episodes in the format of
docs/data-format.md (flow/data/format.py), one episode per camera:

- `static`: a third-person camera near the scenario's camera (pose jittered per episode);
- `ego`: an egocentric-style head camera that looks at the workspace from one side,
  moving with smooth random head motion (translation, gaze drift that follows the
  hand, roll) — the camera pose of every frame is recorded.

The demonstrator is the scripted policy with the floating hand (`--policy scripted
--embodiment hand`) when that policy is registered, else the affordance pipeline
(oracle grounder + keypoint flow) with the Franka gripper as the "hand".

Rendering (RGB-D, masks, the solid value-noise texture every surface is shaded with so a point
tracker can follow it) and the camera rigs are in `runtime.record_render`.
What each demonstration draws before it runs (split, object instances, layout) is in
`runtime.record_draw`.

Privileged ground truth (gt/) holds a per-frame part image and the world pose of
every rigid part, so `bridgeact data check` can compute the true motion of any
pixel's surface point.
"""
from __future__ import annotations

import json
import os
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from bridgeact.flow.data.format import EpisodeWriter
from bridgeact.runtime._pb import quiet
from bridgeact.runtime.record_draw import Episode, draw_episode, object_text, seed_hash, task_text
from bridgeact.runtime.record_render import HeadRig, PartTable, Renderer, StaticRig, build_parts
from bridgeact.scenarios import DIR as SCENARIO_DIR  # the shipped scenarios, found through their package

CAMERA_MODES = ("static", "ego")
TICK_HZ = 20


# ----------------------------------------------------------------------------- scenarios

def scenarios_by_op(directory: str | os.PathLike = SCENARIO_DIR) -> dict[str, list[str]]:
    """op → scenario files whose last step is that op."""
    from bridgeact.runtime.scenario import ScenarioError, load_scenario

    out: dict[str, list[str]] = {}
    for path in sorted(Path(directory).glob("*.yaml")):
        try:
            scn = load_scenario(path)
        except ScenarioError:
            continue
        if scn.steps:
            out.setdefault(scn.steps[-1].op, []).append(str(path))
    return out


def demonstrator(embodiment: str = "hand") -> tuple[str, str]:
    """(policy, embodiment) used for demonstrations: the scripted policy with `embodiment` ("hand", the
    floating "human" hand, or "franka": robot demonstrations, the embodiment the runtime executes with)."""
    from bridgeact.runtime.policies import POLICIES

    return ("scripted", embodiment) if "scripted" in POLICIES else ("affordance", "franka")


# ----------------------------------------------------------------------------- one demonstration

@dataclass
class RecordOptions:
    out: str
    cameras: tuple[str, ...] = CAMERA_MODES
    fps: int = 10
    width: int = 320
    height: int = 240
    fov_deg: float = 45.0
    n_instances: int = 16
    rgb_ext: str = ".jpg"
    keep_failed: bool = False
    with_gt: bool = True
    shadow: bool = False  # moving shadows are texture that LK follows: off by default
    depth_noise_mm: float = 0.0
    max_time_s: float | None = None  # cap the demonstration's sim time
    # fraction of demonstrations whose script first pushes the tool off course and records the
    # correction (scripts with a perturbed approach: cut, hang_on); the push itself is stored as a skip window
    perturb: float = 0.0
    embodiment: str = "hand"  # the demonstrator's: "hand" (the "human") or "franka" (robot demonstrations)

    def __post_init__(self) -> None:
        from bridgeact.runtime.scripted.core import EMBODIMENTS

        if self.embodiment not in EMBODIMENTS:
            raise ValueError(f"`embodiment` must be one of {', '.join(EMBODIMENTS)}, got {self.embodiment!r}")
        if TICK_HZ % self.fps != 0 or self.fps < 10:
            raise ValueError(f"`fps` must be ≥ 10 and divide {TICK_HZ} (10 or 20), got {self.fps}")
        for c in self.cameras:
            if camera_mode(c) not in CAMERA_MODES:
                raise ValueError(f"camera mode `{c}` unknown; use {', '.join(CAMERA_MODES)}")
        if not 0.0 <= self.perturb <= 1.0:
            raise ValueError(f"`perturb` must be a fraction in [0, 1], got {self.perturb}")
        if not (32 <= self.width <= 1920 and 32 <= self.height <= 1080):
            raise ValueError(f"resolution {self.width}x{self.height} out of range (32..1920 x 32..1080)")
        if self.n_instances < 3:
            raise ValueError("`n_instances` must be ≥ 3 (train/val/test split by instance)")


def camera_mode(view: str) -> str:
    """`static`, `static2`, `ego3` … → the view's mode (`static` or `ego`)."""
    return view.rstrip("0123456789")


def camera_views(modes: Sequence[str], views: int = 1) -> tuple[str, ...]:
    """Views per demonstration: ('static', 'ego'), 2 → ('static', 'ego', 'static2', 'ego2').

    Every view is its own episode (its own video) with an independently drawn viewpoint.
    """
    if views < 1:
        raise ValueError(f"`views` must be ≥ 1, got {views}")
    return tuple(m if k == 0 else f"{m}{k + 1}" for k in range(views) for m in modes)


def _segments(result: dict[str, Any], t0: float) -> list[dict[str, Any]]:
    segs, t = [], t0
    for s in result.get("steps", []):
        dt = float(s.get("sim_time_s", 0.0))
        if s.get("status") == "NOT_RUN":
            break
        segs.append({"op": s["op"], "target": s["target"], "tool": s.get("tool"), "t0": round(t, 3),
                     "t1": round(t + dt, 3), "status": s["status"]})
        t += dt
    return segs


class _Cameras:
    """The run's tick hook: on the first tick builds the part tables, the renderer and one rig and episode
    writer per view; every `TICK_HZ // fps` ticks renders each view and appends the frame."""

    def __init__(self, ep: Episode, name: str, opts: RecordOptions, perturb: dict[str, Any] | None) -> None:
        self.ep, self.name, self.opts, self.perturb = ep, name, opts, perturb
        self.writers: dict[str, EpisodeWriter] = {}
        self.state: dict[str, Any] = {}
        self.every = TICK_HZ // opts.fps
        self.obj_ids = [o.id for o in ep.scn.objects]

    def __call__(self, world: Any, tick: int) -> None:
        state = self.state
        if "parts" not in state:
            self._start(world)
        if world.labels is not state.get("labels"):  # bodies added mid-episode: extend the tables
            if "labels" in state:
                state["parts"], state["instances"] = build_parts(world, self.obj_ids, state["parts"])
                state["renderer"].set_parts(state["parts"])
            state["labels"] = world.labels
        if tick % self.every == 0:
            self._capture(world)

    def _start(self, world: Any) -> None:
        ep, opts, state, rng = self.ep, self.opts, self.state, self.ep.rng
        if self.perturb is not None:
            world.demo_perturb = self.perturb  # read by the scripts with a perturbed approach
        parts, instances = build_parts(world, self.obj_ids)
        state["parts"], state["instances"] = parts, instances
        tex_seed = int(rng.integers(0, 2**20))
        state["renderer"] = Renderer(world.cid, opts.width, opts.height, opts.fov_deg, 0.05, 4.0, parts,
                                     world.table, tex_seed, opts.shadow)
        focus = [ep.main.target] + ([ep.main.tool] if ep.main.tool else [])  # the interaction, not the whole table
        centre = np.mean([world.object_pose(o)[:3, 3] for o in focus], axis=0)
        centre[2] = 0.05
        rigs = {"static": lambda: StaticRig(ep.scn, centre, rng), "ego": lambda: HeadRig(centre, rng)}
        state["rigs"] = {cam: rigs[camera_mode(cam)]() for cam in opts.cameras}
        state["t0"] = world.sim_time
        for cam in opts.cameras:
            self.writers[cam] = EpisodeWriter(Path(opts.out) / f"{self.name}_{cam}", opts.rgb_ext, with_gt=opts.with_gt)

    def _capture(self, world: Any) -> None:
        opts, state = self.opts, self.state
        parts: PartTable = state["parts"]
        poses = parts.poses(world.cid)  # (P+1, 4, 4) world pose of each rigid part
        hand = poses[parts.hand_part][:3, 3] if parts.hand_part else None
        for cam in opts.cameras:
            T = state["rigs"][cam].pose(world.sim_time - state["t0"], hand)  # T_world_cam
            fr = state["renderer"].capture(T, poses)
            depth = fr["depth"]
            if opts.depth_noise_mm > 0:
                noise = self.ep.rng.normal(0, opts.depth_noise_mm / 1000.0, depth.shape).astype(np.float32)
                depth = np.where(depth > 0, depth + noise, 0.0)
            self.writers[cam].add(fr["rgb"], depth, fr["mask"], state["renderer"].K, T, world.sim_time - state["t0"],
                                  part=fr["part"], part_pose=poses)


def _episode_meta(op: str, scenario: str, index: int, seed: int, ep: Episode, cams: _Cameras,
                  result: dict[str, Any], policy: str, embodiment: str) -> dict[str, Any]:
    """meta.json's shared part (docs/data-format.md): roles, instances, task text, split, segments, skips."""
    objs = {o.id: o for o in ep.scn.objects}
    main, inst_names, t0 = ep.main, ep.inst_names, cams.state["t0"]
    instances = cams.state["instances"]
    for v in instances.values():
        if v["id"] in objs:
            o = objs[v["id"]]
            v.update(type=o.type, text=object_text(o), instance=inst_names[o.id],
                     role="target" if o.id == main.target else "tool" if o.id == main.tool else "other")

    def role(oid: str) -> dict[str, str]:
        if oid == "hand":
            return {"id": "hand", "type": "hand", "text": "hand", "instance": "hand"}
        return {"id": oid, "type": objs[oid].type, "text": object_text(objs[oid]), "instance": inst_names[oid]}

    tool_id = main.tool if main.tool else "hand"
    ok = bool(result.get("success"))
    return {"op": op, "tool": role(tool_id), "target": role(main.target),
            "instruction": task_text(op, role(tool_id)["text"], role(main.target)["text"]),
            "scenario_instruction": ep.base.instruction, "object_instance": inst_names[main.target],
            "object_instances": inst_names, "split": ep.split, "fps": cams.opts.fps,
            "instances": {str(k): v for k, v in instances.items()},
            "segments": _segments(result, 0.0), "success": ok,
            "skip": [[round(a - t0, 3), round(b - t0, 3)] for a, b in (cams.perturb or {}).get("skip", [])],
            "source": {"simulator": "pybullet", "scenario": Path(scenario).name, "policy": policy,
                       "embodiment": embodiment, "seed": ep.run_seed, "recorder_seed": seed, "index": index}}


def record_one(op: str, scenario: str, index: int, seed: int, opts: RecordOptions) -> dict[str, Any]:
    """Run one demonstration; write one episode per camera mode. → summary dict."""
    from bridgeact.runtime.executor import RunOptions, run_steps

    wall0 = time.perf_counter()
    ep = draw_episode(op, scenario, index, seed, opts)
    policy, embodiment = demonstrator(opts.embodiment)
    name = episode_name(op, seed, index)
    prng = np.random.default_rng(np.random.SeedSequence([seed, seed_hash(op) % 2**31, index, 1]))  # its own stream
    perturb = {"rng": prng, "skip": []} if opts.perturb > 0 and prng.random() < opts.perturb else None
    cams = _Cameras(ep, name, opts, perturb)
    ropts = RunOptions(seed=ep.run_seed, policy=policy, embodiment=embodiment, on_tick=cams, renderer="tiny")
    try:
        with quiet():
            result = run_steps(ep.scn, ep.steps, ropts)
    except Exception as e:  # noqa: BLE001 - one failed demonstration never stops a batch
        result = {"success": False, "failure": {"reason": f"{type(e).__name__}: {e}"}, "steps": []}
        if os.environ.get("BRIDGEACT_VERBOSE"):
            traceback.print_exc()
    ok = bool(result.get("success"))
    out = {"episode": name, "op": op, "success": ok, "wall_s": 0.0, "frames": 0, "written": []}
    if not cams.writers:
        out["failure"] = (result.get("failure") or {}).get("reason", "no frames")
        return out
    meta = _episode_meta(op, scenario, index, seed, ep, cams, result, policy, embodiment)
    if not ok and not opts.keep_failed:
        import shutil

        for w in cams.writers.values():
            shutil.rmtree(w.root, ignore_errors=True)
        out["failure"] = (result.get("failure") or {}).get("reason", "?")
        out["wall_s"] = round(time.perf_counter() - wall0, 2)
        return out
    parts = cams.state["parts"]
    for cam, w in cams.writers.items():
        w.close({**meta, "episode": f"{name}_{cam}", "camera_mode": camera_mode(cam), "view": cam,
                 "width": opts.width, "height": opts.height},
                gt_extra={"hand_part": np.int64(parts.hand_part), "part_instance": np.concatenate([[0], parts.instance_of])})
        out["written"].append(str(w.root))
        out["frames"] = w.n
    out["wall_s"] = round(time.perf_counter() - wall0, 2)
    out["sim_s"] = result.get("sim_time_s")
    return out


def _job(args: tuple) -> dict[str, Any]:
    return record_one(*args)


def episode_name(op: str, seed: int, index: int) -> str:
    return f"{op}_{seed:04d}_{index:05d}"


def recorded(op: str, seed: int, index: int, opts: RecordOptions) -> list[str] | None:
    """The episode folders of demonstration (op, seed, index) when every camera's is complete in
    `opts.out` (meta.json written, and gt/poses.npz with ground truth), else None."""
    roots = [Path(opts.out) / f"{episode_name(op, seed, index)}_{cam}" for cam in opts.cameras]
    done = all((r / "meta.json").is_file() and (not opts.with_gt or (r / "gt" / "poses.npz").is_file()) for r in roots)
    return [str(r) for r in roots] if done else None


def _resumed(op: str, seed: int, index: int, written: list[str]) -> dict[str, Any]:
    with open(Path(written[0]) / "meta.json") as f:
        frames = int(json.load(f)["n_frames"])
    return {"episode": episode_name(op, seed, index), "op": op, "success": True, "wall_s": 0.0, "frames": frames,
            "written": written, "resumed": True}


def record(ops: Sequence[str], episodes: int, seed: int, opts: RecordOptions, jobs: int | None = 1,
           scenario_dir: str | os.PathLike = SCENARIO_DIR, progress: bool = True, backend: str = "local",
           address: str | None = None, resume: bool = False) -> dict[str, Any]:
    """Record `episodes` demonstrations per op (with up to 2x attempts for failures), one task per
    demonstration on a `bridgeact.parallel` backend. With `resume`, a demonstration whose episodes are
    complete in `opts.out` is kept, not recorded again (the same attempts are made, so a resumed run
    writes what an uninterrupted one would)."""
    from bridgeact.parallel import TaskRunner

    avail = scenarios_by_op(scenario_dir)
    missing = [o for o in ops if o not in avail]
    if missing:
        raise ValueError(f"no scenario under {scenario_dir} ends with op {', '.join(missing)}; "
                         f"available: {', '.join(sorted(avail)) or 'none'}")
    os.makedirs(opts.out, exist_ok=True)
    summary: dict[str, Any] = {"demos": [], "ops": list(ops), "seed": seed, "demonstrator": demonstrator(opts.embodiment)}
    wall0 = time.perf_counter()
    pending = {op: episodes for op in ops}
    attempt = {op: 0 for op in ops}
    with TaskRunner(backend, jobs, address, progress=progress, desc="record", unit="demo") as runner:
        for round_ in range(3):
            tasks = []
            for op in ops:
                files = avail[op]
                n = pending[op] if round_ == 0 else min(pending[op], episodes)
                for _ in range(n):
                    i = attempt[op]
                    attempt[op] += 1
                    done = recorded(op, seed, i, opts) if resume else None
                    if done:
                        summary["demos"].append(_resumed(op, seed, i, done))
                        pending[op] -= 1
                    else:
                        tasks.append((op, files[i % len(files)], i, seed, opts))
            for _, r in runner.imap(_job, tasks):
                summary["demos"].append(r)
                if r["success"] or opts.keep_failed:
                    pending[r["op"]] -= 1
            if all(v <= 0 for v in pending.values()):
                break
    demos = summary["demos"]
    ok = [d for d in demos if d["success"]]
    summary.update(wall_s=round(time.perf_counter() - wall0, 1), attempted=len(demos), succeeded=len(ok),
                   resumed=sum(bool(d.get("resumed")) for d in demos),
                   episodes_written=sum(len(d["written"]) for d in demos),
                   wall_per_demo_s=round(float(np.mean([d["wall_s"] for d in demos])), 2) if demos else 0.0)
    with open(Path(opts.out) / f"record_summary_{seed}.json", "w") as f:
        json.dump(summary, f, indent=1)
    return summary
