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

Rendering: pybullet's TinyRenderer draws flat-coloured surfaces, on which no point
tracker works (and no real object looks like that). The recorder therefore shades
every rendered surface with a solid (3-D) value-noise texture attached to the part
it belongs to — computed from the rendered depth and segmentation, exactly as a
texture would be, so it moves with the surface. Only the renderer uses that
privileged state; the builder sees RGB, depth, masks, intrinsics and camera poses.

Privileged ground truth (gt/) holds a per-frame part image and the world pose of
every rigid part, so `bridgeact data check` can compute the true motion of any
pixel's surface point.
"""
from __future__ import annotations

import copy
import hashlib
import json
import math
import os
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from flow.data.format import EpisodeWriter
from runtime._pb import p, quiet
from runtime.camera import look_at_pose
from runtime.spec import NAMED_COLORS, Scenario

SCENARIO_DIR = Path(__file__).resolve().parents[1] / "scenarios"
CAMERA_MODES = ("static", "ego")
PALETTE = ("red", "green", "blue", "yellow", "orange", "purple", "pink", "white", "gray", "brown", "cyan")
SPLIT_FRACTIONS = (("train", 0.7), ("val", 0.1), ("test", 0.2))
SINGLE_OPS = ("open", "close", "pickup", "push", "pull", "press")
O2O_OPS = ("place", "pour", "hang_on", "cut")
FURNITURE = ("oven", "cabinet", "drawer", "hook", "button")
TICK_HZ = 20


# ----------------------------------------------------------------------------- instances

def _h(*parts: Any) -> int:
    return int.from_bytes(hashlib.sha1("/".join(map(str, parts)).encode()).digest()[:8], "little")


def instance_split(type_: str, k: int, n_instances: int) -> str:
    """Deterministic split of instance k of a type: a fixed permutation cut 70/10/20."""
    order = np.random.default_rng(_h("split", type_) % 2**32).permutation(n_instances)
    rank = int(np.where(order == k)[0][0])
    n_test = max(1, round(0.2 * n_instances))
    n_val = max(1, round(0.1 * n_instances))
    return "test" if rank < n_test else "val" if rank < n_test + n_val else "train"


def make_instance(spec, k: int) -> None:
    """Turn an ObjectSpec into instance k of its type in place: size and colour jitter."""
    rng = np.random.default_rng(_h("instance", spec.type, k) % 2**32)
    lo, hi = (0.9, 1.1) if spec.type in FURNITURE else (0.85, 1.15)
    size = {}
    for key, v in spec.size.items():
        size[key] = v if key == "wall" else float(v * rng.uniform(lo, hi))
    if spec.type in ("cup", "mug", "bottle") and "radius" in size:
        size["radius"] = min(size["radius"], 0.035)  # still fits between the fingers
    spec.size = size
    name = PALETTE[int(rng.integers(len(PALETTE)))]
    base = np.array(NAMED_COLORS[name])
    spec.color = tuple(float(c) for c in np.clip(base + rng.normal(0, 0.04, 3), 0, 1))
    spec.color_name = name


def object_text(spec) -> str:
    t = spec.type.replace("_", " ")
    return f"{spec.color_name} {t}" if spec.color_name else t


def task_text(op: str, tool: str, target: str) -> str:
    """The textual template the flow model reads (same as flow.data.annotate.task_text)."""
    from flow.data.annotate import task_text as tt

    return tt(op, tool, target)


# ----------------------------------------------------------------------------- scenarios

def scenarios_by_op(directory: str | os.PathLike = SCENARIO_DIR) -> dict[str, list[str]]:
    """op → scenario files whose last step is that op."""
    from runtime.scenario import ScenarioError, load_scenario

    out: dict[str, list[str]] = {}
    for path in sorted(Path(directory).glob("*.yaml")):
        try:
            scn = load_scenario(path)
        except ScenarioError:
            continue
        if scn.steps:
            out.setdefault(scn.steps[-1].op, []).append(str(path))
    return out


def demonstrator() -> tuple[str, str]:
    """(policy, embodiment) used for demonstrations."""
    from runtime.policies import POLICIES

    return ("scripted", "hand") if "scripted" in POLICIES else ("affordance", "franka")


# ----------------------------------------------------------------------------- cameras

def view_matrix(T_world_cam: np.ndarray) -> list[float]:
    """pybullet (OpenGL, column-major) view matrix of an OpenCV-convention camera pose."""
    T_cam_world = np.linalg.inv(T_world_cam)
    gl = np.diag([1.0, -1.0, -1.0, 1.0]) @ T_cam_world
    return gl.T.reshape(-1).tolist()


def intrinsics(width: int, height: int, fov_deg: float) -> np.ndarray:
    """Pinhole K for pybullet's vertical FOV; pixel (u, v) = centre of pixel column u, row v."""
    f = (height / 2) / math.tan(math.radians(fov_deg) / 2)
    return np.array([[f, 0, width / 2 - 0.5], [0, f, height / 2 - 0.5], [0, 0, 1.0]])


def _roll(T: np.ndarray, deg: float) -> np.ndarray:
    a = math.radians(deg)
    R = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    out = T.copy()
    out[:3, :3] = T[:3, :3] @ R
    return out


class StaticRig:
    """The scenario camera's viewing direction, 0.75-0.9 m from the workspace centre, jittered."""

    def __init__(self, scn: Scenario, centre: np.ndarray, rng: np.random.Generator) -> None:
        d = np.asarray(scn.camera.position, float) - np.asarray(scn.camera.look_at, float)
        d /= np.linalg.norm(d)
        at = np.asarray(centre, float) + rng.uniform(-0.03, 0.03, 3)
        eye = at + d * rng.uniform(0.75, 0.9) + rng.uniform(-0.06, 0.06, 3)
        self.T = look_at_pose(eye, at)

    def pose(self, t: float, hand: np.ndarray | None) -> np.ndarray:
        return self.T


class HeadRig:
    """Egocentric-style head: a side/back viewpoint with smooth random head motion."""

    def __init__(self, centre: np.ndarray, rng: np.random.Generator) -> None:
        side = rng.choice([-1.0, 1.0])
        az = math.radians(side * rng.uniform(70, 150))  # from +x, around the workspace centre
        dist, height = rng.uniform(0.3, 0.45), rng.uniform(0.35, 0.5)
        self.centre = np.asarray(centre, float)
        self.base = self.centre + np.array([dist * math.cos(az), dist * math.sin(az), height])
        self.amp = rng.uniform(0.01, 0.03, (3, 3))  # (component, axis) metres
        self.freq = rng.uniform(0.1, 0.6, (3, 3))  # Hz
        self.phase = rng.uniform(0, 2 * math.pi, (3, 3))
        self.gaze_amp = rng.uniform(0.01, 0.03, 3)
        self.gaze_f = rng.uniform(0.1, 0.4, 3)
        self.gaze_ph = rng.uniform(0, 2 * math.pi, 3)
        self.roll_amp, self.roll_f, self.roll_ph = rng.uniform(1, 4), rng.uniform(0.1, 0.4), rng.uniform(0, 6.3)
        self.follow = rng.uniform(0.2, 0.5)
        self.gaze: np.ndarray | None = None

    def pose(self, t: float, hand: np.ndarray | None) -> np.ndarray:
        eye = self.base + (self.amp * np.sin(2 * math.pi * self.freq * t + self.phase)).sum(0)
        goal = self.centre + self.gaze_amp * np.sin(2 * math.pi * self.gaze_f * t + self.gaze_ph)
        if hand is not None:
            goal = goal + self.follow * (np.asarray(hand) - self.centre)
        self.gaze = goal if self.gaze is None else self.gaze + 0.2 * (goal - self.gaze)  # smooth pursuit
        return _roll(look_at_pose(eye, self.gaze), self.roll_amp * math.sin(2 * math.pi * self.roll_f * t + self.roll_ph))


# ----------------------------------------------------------------------------- solid texture

_TABLE = np.random.default_rng(20240611).random(1 << 16).astype(np.float32)


def value_noise(P: np.ndarray, scale: float, seed: int) -> np.ndarray:
    """Trilinear value noise in [0, 1] at points P (N, 3) (metres), lattice spacing `scale`."""
    q = P.astype(np.float32) / np.float32(scale)
    fl = np.floor(q)
    f = q - fl
    f = f * f * (3 - 2 * f)
    i = fl.astype(np.int64)
    hx = (i[:, 0] * 73856093 + seed * 2654435761) & 0xFFFFFFFF
    hy, hz = i[:, 1] * 19349663, i[:, 2] * 83492791
    out = np.zeros(len(P), np.float32)
    for dx in (0, 1):
        wx = f[:, 0] if dx else 1 - f[:, 0]
        for dy in (0, 1):
            wxy = wx * (f[:, 1] if dy else 1 - f[:, 1])
            for dz in (0, 1):
                h = (hx + dx * 73856093) ^ (hy + dy * 19349663) ^ (hz + dz * 83492791)
                h = (h ^ (h >> 16)) & 0xFFFF
                out += wxy * (f[:, 2] if dz else 1 - f[:, 2]) * _TABLE[h]
    return out


def solid_texture(P_local: np.ndarray, seed: int) -> np.ndarray:
    """Brightness factor (N,) in ~[0.55, 1.35] of a two-scale solid texture."""
    n = 0.6 * value_noise(P_local, 0.008, seed) + 0.4 * value_noise(P_local, 0.0035, seed + 1)
    return 0.55 + 0.8 * n


# ----------------------------------------------------------------------------- parts and rendering

def _link_pose(cid: int, body: int, link: int) -> np.ndarray:
    from runtime.robot import pose_matrix

    if link < 0:
        pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=cid)
    else:
        st = p.getLinkState(body, link, computeForwardKinematics=True, physicsClientId=cid)
        pos, quat = st[4], st[5]
    return pose_matrix(pos, quat)


@dataclass
class PartTable:
    """Every rigid (body, link) that can appear in a frame: seg value → part id, instance id."""

    seg_values: np.ndarray  # (P,) pybullet seg value of part id 1..P
    bodies: list[tuple[int, int]]
    instance_of: np.ndarray  # (P,) instance (mask value) of each part
    hand_part: int  # part id whose pose is "the hand" (0 if none)

    last: dict[int, np.ndarray] = field(default_factory=dict)

    def poses(self, cid: int) -> np.ndarray:
        out = np.tile(np.eye(4), (len(self.bodies) + 1, 1, 1))
        for i, (b, l) in enumerate(self.bodies, start=1):
            try:
                out[i] = self.last[i] = _link_pose(cid, b, l)
            except p.error:  # removed mid-episode (e.g. a fruit replaced by its halves)
                out[i] = self.last.get(i, np.eye(4))
        return out


def hand_body(world) -> tuple[int, list[int], bool]:
    """(body, links, floating) of the demonstrator's hand: the floating hand when it replaced the
    Franka (`world.robot.label == "hand"`), else the Franka's hand and fingers (links 8-10)."""
    r = world.robot
    if getattr(r, "label", "robot") == "hand":
        return r.body, list(range(-1, p.getNumJoints(r.body, physicsClientId=world.cid))), True
    return r.body, [8, 9, 10], False


def build_parts(world, object_ids: list[str], table: PartTable | None = None
                ) -> tuple[PartTable, dict[int, dict[str, Any]]]:
    """Part table + mask instance table (1..n objects, then hand, then other robot links).

    With `table`, only (body, link)s not yet known are appended (ids stay stable when a
    monitor adds bodies mid-episode, e.g. fruit halves)."""
    cid = world.cid
    if table is None:
        table = PartTable(np.zeros(0, np.int64), [], np.zeros(0, np.int64), 0)
    seg, bodies, inst = list(table.seg_values), list(table.bodies), list(table.instance_of)
    known = set(bodies)
    instances: dict[int, dict[str, Any]] = {}

    def add_body(body: int, links: list[int], iid: int) -> None:
        for link in links:
            if (body, link) in known:
                continue
            known.add((body, link))
            seg.append(body + ((link + 1) << 24))
            bodies.append((body, link))
            inst.append(iid)

    for k, oid in enumerate(object_ids, start=1):
        b = world.objects[oid]
        n = p.getNumJoints(b.body, physicsClientId=cid)
        add_body(b.body, list(range(-1, n)), k)
        for extra in b.extra_bodies:
            add_body(extra, [-1], k)
        instances[k] = {"id": oid}
    hb, hlinks, floating = hand_body(world)
    hid = len(object_ids) + 1
    instances[hid] = {"id": "hand", "type": "hand", "role": "hand"}
    hand_part = table.hand_part
    if not hand_part:
        hand_part = len(bodies) + 1  # the palm (floating hand base) or panda_hand (link 8)
    add_body(hb, hlinks, hid)
    if not floating:
        n_rob = p.getNumJoints(hb, physicsClientId=cid)
        rest = [l for l in range(-1, n_rob) if l not in hlinks]
        instances[hid + 1] = {"id": "robot", "type": "robot", "role": "other"}
        add_body(hb, rest, hid + 1)
    return PartTable(np.array(seg, np.int64), bodies, np.array(inst, np.int64), hand_part), instances


class Renderer:
    """RGB-D + seg capture from an arbitrary pose, with the solid texture applied."""

    def __init__(self, cid: int, width: int, height: int, fov_deg: float, near: float, far: float,
                 parts: PartTable, table_body: int, tex_seed: int, shadow: bool = True) -> None:
        self.cid, self.W, self.H = cid, width, height
        self.near, self.far = near, far
        self.proj = p.computeProjectionMatrixFOV(fov_deg, width / height, near, far)
        self.K = intrinsics(width, height, fov_deg)
        self.table, self.tex_seed, self.shadow = table_body, tex_seed, shadow
        self.set_parts(parts)
        vs, us = np.mgrid[0:height, 0:width]
        self.rays = np.stack([(us - self.K[0, 2]) / self.K[0, 0], (vs - self.K[1, 2]) / self.K[1, 1],
                              np.ones_like(us, float)], -1).reshape(-1, 3)

    def set_parts(self, parts: PartTable) -> None:
        self.parts = parts
        keys = np.concatenate([[self.table + (0 << 24)], parts.seg_values])
        order = np.argsort(keys)
        self.sorted_keys, self.sorted_ids = keys[order], np.arange(len(keys))[order]

    def capture(self, T_world_cam: np.ndarray, part_poses: np.ndarray) -> dict[str, np.ndarray]:
        with quiet():
            _, _, rgba, zbuf, seg = p.getCameraImage(
                self.W, self.H, view_matrix(T_world_cam), self.proj, renderer=p.ER_TINY_RENDERER,
                shadow=int(self.shadow), flags=p.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX, physicsClientId=self.cid)
        rgb = np.reshape(np.asarray(rgba, np.uint8), (self.H, self.W, 4))[..., :3].astype(np.float32)
        z = np.reshape(np.asarray(zbuf, np.float32), (self.H, self.W))
        seg = np.reshape(np.asarray(seg, np.int64), (self.H, self.W))
        depth = (self.far * self.near / (self.far - (self.far - self.near) * z)).astype(np.float32)
        depth[z >= 1.0] = 0.0
        # seg value → index in lut (0 = table, 1..P = parts, -1 = unknown/background)
        flat = seg.reshape(-1)
        pos = np.clip(np.searchsorted(self.sorted_keys, flat), 0, len(self.sorted_keys) - 1)
        hit = self.sorted_keys[pos] == flat
        idx = np.where(hit, self.sorted_ids[pos], -1)
        # solid texture: world point of every pixel → its part's local frame → noise
        d = depth.reshape(-1)
        ok = (idx >= 0) & (d > 0)
        Pc = self.rays[ok] * d[ok, None]
        Pw = Pc @ T_world_cam[:3, :3].T + T_world_cam[:3, 3]
        ids = idx[ok]
        fac = np.ones(len(ids), np.float32)
        order = np.argsort(ids, kind="stable")
        uniq, start = np.unique(ids[order], return_index=True)
        for pid, a, b in zip(uniq, start, np.r_[start[1:], len(order)]):
            sel = order[a:b]
            T = part_poses[pid] if pid > 0 else np.eye(4)
            local = (Pw[sel] - T[:3, 3]) @ T[:3, :3]
            fac[sel] = solid_texture(local, self.tex_seed + int(pid) * 7)
        img = rgb.reshape(-1, 3)
        img[ok] *= fac[:, None]
        rgb8 = np.clip(img, 0, 255).astype(np.uint8).reshape(self.H, self.W, 3)
        part = np.zeros(self.H * self.W, np.int64)
        part[idx > 0] = idx[idx > 0]
        mask = np.zeros(self.H * self.W, np.int64)
        mask[idx > 0] = self.parts.instance_of[idx[idx > 0] - 1]
        return {"rgb": rgb8, "depth": depth, "mask": mask.reshape(self.H, self.W).astype(np.uint8),
                "part": part.reshape(self.H, self.W).astype(np.uint8)}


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

    def __post_init__(self) -> None:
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


def record_one(op: str, scenario: str, index: int, seed: int, opts: RecordOptions) -> dict[str, Any]:
    """Run one demonstration; write one episode per camera mode. → summary dict."""
    from runtime.executor import RunOptions, run_steps
    from runtime.scenario import ScenarioError, apply_randomization, load_scenario

    wall0 = time.perf_counter()
    rng = np.random.default_rng(np.random.SeedSequence([seed, _h(op) % 2**31, index]))
    from agent.plan import canonicalize

    base = load_scenario(scenario)
    steps = canonicalize(base.steps, base.objects)  # inserts the grasp an op needs, as `bridgeact run` does
    main = steps[-1]
    split = rng.choice([s for s, _ in SPLIT_FRACTIONS], p=[f for _, f in SPLIT_FRACTIONS])
    scn = copy.deepcopy(base)
    if opts.max_time_s:
        scn.time_s = min(scn.time_s, opts.max_time_s)
    inst_names: dict[str, str] = {}
    for o in scn.objects:
        pool = [k for k in range(opts.n_instances) if instance_split(o.type, k, opts.n_instances) == split]
        k = int(rng.choice(pool))
        make_instance(o, k)
        inst_names[o.id] = f"{o.type}_{k:02d}"
    run_seed = int(rng.integers(0, 2**31 - 1))
    for _ in range(20):  # jittered sizes may not fit the randomised layout: redraw the layout
        try:
            apply_randomization(scn, run_seed)
            break
        except ScenarioError:
            run_seed = int(rng.integers(0, 2**31 - 1))
    policy, embodiment = demonstrator()
    name = f"{op}_{seed:04d}_{index:05d}"
    writers: dict[str, EpisodeWriter] = {}
    state: dict[str, Any] = {}
    prng = np.random.default_rng(np.random.SeedSequence([seed, _h(op) % 2**31, index, 1]))  # its own stream
    perturb = {"rng": prng, "skip": []} if opts.perturb > 0 and prng.random() < opts.perturb else None
    every = TICK_HZ // opts.fps
    obj_ids = [o.id for o in scn.objects]

    def on_tick(world, tick: int) -> None:
        if "parts" not in state:
            if perturb is not None:
                world.demo_perturb = perturb  # read by the scripts with a perturbed approach
            parts, instances = build_parts(world, obj_ids)
            state["parts"], state["instances"] = parts, instances
            tex_seed = int(rng.integers(0, 2**20))
            state["renderer"] = Renderer(world.cid, opts.width, opts.height, opts.fov_deg, 0.05, 4.0, parts,
                                         world.table, tex_seed, opts.shadow)
            focus = [main.target] + ([main.tool] if main.tool else [])  # look at the interaction, not the whole table
            centre = np.mean([world.object_pose(o)[:3, 3] for o in focus], axis=0)
            centre[2] = 0.05
            rigs = {"static": lambda: StaticRig(scn, centre, rng), "ego": lambda: HeadRig(centre, rng)}
            state["rigs"] = {cam: rigs[camera_mode(cam)]() for cam in opts.cameras}
            state["t0"] = world.sim_time
            for cam in opts.cameras:
                writers[cam] = EpisodeWriter(Path(opts.out) / f"{name}_{cam}", opts.rgb_ext, with_gt=opts.with_gt)
        if world.labels is not state.get("labels"):  # bodies added mid-episode: extend the tables
            if "labels" in state:
                state["parts"], state["instances"] = build_parts(world, obj_ids, state["parts"])
                state["renderer"].set_parts(state["parts"])
            state["labels"] = world.labels
        if tick % every:
            return
        parts: PartTable = state["parts"]
        poses = parts.poses(world.cid)
        hand = poses[parts.hand_part][:3, 3] if parts.hand_part else None
        for cam in opts.cameras:
            T = state["rigs"][cam].pose(world.sim_time - state["t0"], hand)
            fr = state["renderer"].capture(T, poses)
            depth = fr["depth"]
            if opts.depth_noise_mm > 0:
                noise = rng.normal(0, opts.depth_noise_mm / 1000.0, depth.shape).astype(np.float32)
                depth = np.where(depth > 0, depth + noise, 0.0)
            writers[cam].add(fr["rgb"], depth, fr["mask"], state["renderer"].K, T, world.sim_time - state["t0"],
                             part=fr["part"], part_pose=poses)

    ropts = RunOptions(seed=run_seed, policy=policy, embodiment=embodiment, on_tick=on_tick, renderer="tiny")
    try:
        with quiet():
            result = run_steps(scn, steps, ropts)
    except Exception as e:  # noqa: BLE001 - one failed demonstration never stops a batch
        result = {"success": False, "failure": {"reason": f"{type(e).__name__}: {e}"}, "steps": []}
        if os.environ.get("BRIDGEACT_VERBOSE"):
            traceback.print_exc()
    ok = bool(result.get("success"))
    out = {"episode": name, "op": op, "success": ok, "wall_s": 0.0, "frames": 0, "written": []}
    if not writers:
        out["failure"] = (result.get("failure") or {}).get("reason", "no frames")
        return out
    objs = {o.id: o for o in scn.objects}
    instances = state["instances"]
    tool_id = main.tool if main.tool else "hand"
    for k, v in instances.items():
        if v["id"] in objs:
            o = objs[v["id"]]
            v.update(type=o.type, text=object_text(o), instance=inst_names[o.id],
                     role="target" if o.id == main.target else "tool" if o.id == main.tool else "other")
    role = lambda oid: ({"id": "hand", "type": "hand", "text": "hand", "instance": "hand"} if oid == "hand" else  # noqa: E731
                        {"id": oid, "type": objs[oid].type, "text": object_text(objs[oid]), "instance": inst_names[oid]})
    meta = {"op": op, "tool": role(tool_id), "target": role(main.target),
            "instruction": task_text(op, role(tool_id)["text"], role(main.target)["text"]),
            "scenario_instruction": base.instruction, "object_instance": inst_names[main.target],
            "object_instances": inst_names, "split": str(split), "fps": opts.fps,
            "instances": {str(k): v for k, v in instances.items()},
            "segments": _segments(result, 0.0), "success": ok,
            "skip": [[round(a - state["t0"], 3), round(b - state["t0"], 3)] for a, b in (perturb or {}).get("skip", [])],
            "source": {"simulator": "pybullet", "scenario": Path(scenario).name, "policy": policy,
                       "embodiment": embodiment, "seed": run_seed, "recorder_seed": seed, "index": index}}
    if not ok and not opts.keep_failed:
        import shutil

        for w in writers.values():
            shutil.rmtree(w.root, ignore_errors=True)
        out["failure"] = (result.get("failure") or {}).get("reason", "?")
        out["wall_s"] = round(time.perf_counter() - wall0, 2)
        return out
    for cam, w in writers.items():
        w.close({**meta, "episode": f"{name}_{cam}", "camera_mode": camera_mode(cam), "view": cam, "width": opts.width, "height": opts.height},
                gt_extra={"hand_part": np.int64(state["parts"].hand_part),
                          "part_instance": np.concatenate([[0], state["parts"].instance_of])})
        out["written"].append(str(w.root))
        out["frames"] = w.n
    out["wall_s"] = round(time.perf_counter() - wall0, 2)
    out["sim_s"] = result.get("sim_time_s")
    return out


def _job(args: tuple) -> dict[str, Any]:
    return record_one(*args)


def record(ops: Sequence[str], episodes: int, seed: int, opts: RecordOptions, jobs: int = 1,
           scenario_dir: str | os.PathLike = SCENARIO_DIR, progress: bool = True) -> dict[str, Any]:
    """Record `episodes` demonstrations per op (with up to 2x attempts for failures)."""
    from tqdm import tqdm

    avail = scenarios_by_op(scenario_dir)
    missing = [o for o in ops if o not in avail]
    if missing:
        raise ValueError(f"no scenario under {scenario_dir} ends with op {', '.join(missing)}; "
                         f"available: {', '.join(sorted(avail)) or 'none'}")
    os.makedirs(opts.out, exist_ok=True)
    summary: dict[str, Any] = {"demos": [], "ops": list(ops), "seed": seed, "demonstrator": demonstrator()}
    wall0 = time.perf_counter()
    pending = {op: episodes for op in ops}
    attempt = {op: 0 for op in ops}
    bar = tqdm(total=episodes * len(ops), desc="record", unit="demo", disable=not progress)
    import multiprocessing as mp

    pool = mp.get_context("spawn").Pool(jobs) if jobs > 1 else None
    try:
        for round_ in range(3):
            tasks = []
            for op in ops:
                files = avail[op]
                n = pending[op] if round_ == 0 else min(pending[op], episodes)
                for _ in range(n):
                    i = attempt[op]
                    attempt[op] += 1
                    tasks.append((op, files[i % len(files)], i, seed, opts))
            if not tasks:
                break
            it = pool.imap_unordered(_job, tasks) if pool else map(_job, tasks)
            for r in it:
                summary["demos"].append(r)
                if r["success"] or opts.keep_failed:
                    pending[r["op"]] -= 1
                    bar.update(1)
            if all(v <= 0 for v in pending.values()):
                break
    finally:
        if pool:
            pool.close()
            pool.join()
        bar.close()
    demos = summary["demos"]
    ok = [d for d in demos if d["success"]]
    summary.update(wall_s=round(time.perf_counter() - wall0, 1), attempted=len(demos), succeeded=len(ok),
                   episodes_written=sum(len(d["written"]) for d in demos),
                   wall_per_demo_s=round(float(np.mean([d["wall_s"] for d in demos])), 2) if demos else 0.0)
    with open(Path(opts.out) / f"record_summary_{seed}.json", "w") as f:
        json.dump(summary, f, indent=1)
    return summary
