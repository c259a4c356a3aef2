"""`bridgeact data build`: RGB-D episodes → role-conditioned 3D point-flow samples.

The paper's three steps (§III-A) on any folder in the episode format
(docs/data-format.md):

1. task annotation (flow.data.annotate): op, tool and target → text template;
2. masks (given or a segmenter) → uniform point samples inside the tool and
   target masks → 2D tracks (LK + forward–backward check, pluggable);
3. lifting with depth, K and camera poses (ego-motion removed), cleaning
   (open3d statistical outlier removal, hand → gripper-like point set, central
   interaction region), clips of T=4 frames over 1.5 s with a 0.5 s stride.

Sample (flow/dataset.py reads it): scene (Ns, 6) xyz+rgb · tool (Nt, 3) ·
target (Ng, 3) · flow (Nq, T, 3), tool rows first, flow[:, 0] = queries ·
text, op, episode, object_instance; plus camera, t0_s.
"""
from __future__ import annotations

import hashlib
import re
import os
import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import cv2
import numpy as np

from bridgeact.flow.base import CLIP_S, HORIZON, SCENE_RADIUS_M
from bridgeact.flow.data.annotate import ANNOTATORS, HAND, clip_task
from bridgeact.flow.data.contact import HAND_GREY, snap_episode
from bridgeact.flow.data.format import Episode, EpisodeError
from bridgeact.flow.data.lift import apply_models, estimate_poses, gripper_proxy, lift, multi_rigid, sor
from bridgeact.flow.data.track import SEGMENTERS, TRACKERS


@dataclass
class BuildConfig:
    n_scene: int = 2048
    n_tool: int = 96
    n_target: int = 32
    horizon: int = HORIZON
    clip_s: float = CLIP_S
    stride_s: float = 0.5
    n_track: int = 256  # tracked pixels per role and clip (queries are interpolated from them)
    erode_px: int = 2  # keep sampled pixels this far inside the mask (depth edges)
    min_hand_tracks: int = 30  # the palm's rigid motion needs more (the pads sit off the tracked surface)
    min_tracks: int = 12  # fewer reliable tracks for a role → clip dropped
    k_neighbours: int = 10
    sor_neighbours: int = 16
    sor_std: float = 2.0
    region_m: float = SCENE_RADIUS_M  # scene kept within this radius of the interaction centre
    min_motion_m: float = 0.01  # clips where no query moves this far are dropped (0: keep all)
    scene_stride: int = 2
    lk_win: int = 15
    lk_levels: int = 3
    fb_thresh_px: float = 0.5
    max_speed_mps: float = 0.5  # a tracked surface point moving faster between frames is a tracking error
    rigid_thresh_m: float = 0.006  # a track belongs to a rigid part if it stays this close at every frame
    query_track_m: float = 0.015  # queries farther than this (or 3x the track spacing) from every explained track are not used
    part_min_frac: float = 0.1  # a rigid part must explain this share of an instance's tracks
    tracker: str = "lk"
    segmenter: str = "given"
    annotator: str = "metadata"
    shard_size: int = 256
    seed: int = 0
    snap_ops: str = "press"  # comma list: ops whose hand proxy is snapped onto the pushed target (contact.py); "" off
    snap_max_gap_m: float = 0.015  # an episode's proxy farther than this from the target at contact is snapped
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for k in ("n_scene", "n_tool", "n_target", "n_track", "min_tracks", "min_hand_tracks", "k_neighbours", "sor_neighbours",
                  "scene_stride", "shard_size", "lk_levels"):
            if int(getattr(self, k)) < 1:
                raise ValueError(f"`{k}` must be ≥ 1, got {getattr(self, k)}")
        if self.horizon < 2:
            raise ValueError(f"`horizon` must be ≥ 2, got {self.horizon}")
        if not (self.clip_s > 0 and self.stride_s > 0):
            raise ValueError("`clip_s` and `stride_s` must be > 0")
        if not 0 < self.part_min_frac <= 1:
            raise ValueError(f"`part_min_frac` must be in (0, 1], got {self.part_min_frac}")
        if self.rigid_thresh_m <= 0 or self.max_speed_mps <= 0:
            raise ValueError("`rigid_thresh_m` and `max_speed_mps` must be > 0")
        if self.region_m <= 0 or self.min_motion_m < 0 or self.fb_thresh_px <= 0:
            raise ValueError("`region_m` and `fb_thresh_px` must be > 0, `min_motion_m` ≥ 0")
        if self.snap_max_gap_m < 0:
            raise ValueError(f"`snap_max_gap_m` must be ≥ 0, got {self.snap_max_gap_m}")
        if self.tracker not in TRACKERS:
            raise ValueError(f"unknown tracker `{self.tracker}`; known: {', '.join(TRACKERS)}")
        if self.segmenter not in SEGMENTERS:
            raise ValueError(f"unknown segmenter `{self.segmenter}`; known: {', '.join(SEGMENTERS)}")
        if self.annotator not in ANNOTATORS or self.annotator == "vlm":
            raise ValueError(f"annotator `{self.annotator}`: use `metadata` (a VLM annotator needs a model "
                             "callable: build it in Python with flow.data.annotate.VLMAnnotator)")

    def make_tracker(self):
        if self.tracker == "lk":
            return TRACKERS["lk"](win=self.lk_win, levels=self.lk_levels, fb_thresh_px=self.fb_thresh_px)
        return TRACKERS[self.tracker]()


def _pixels(mask: np.ndarray, ids: Sequence[int], depth: np.ndarray, erode: int) -> np.ndarray:
    m = np.isin(mask, ids).astype(np.uint8)
    if erode > 0:
        m = cv2.erode(m, np.ones((2 * erode + 1, 2 * erode + 1), np.uint8))
    vs, us = np.nonzero(m & (depth > 0))
    return np.stack([us, vs], 1).astype(np.float32)


class _Clipper:
    """Per-episode state: frames are loaded once and shared by the overlapping clips."""

    def __init__(self, ep: Episode, cfg: BuildConfig) -> None:
        self.ep, self.cfg = ep, cfg
        self.seg = SEGMENTERS[cfg.segmenter]()
        self.tracker = cfg.make_tracker()
        self.rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, int(hashlib.sha1(ep.name.encode()).hexdigest()[:8], 16)]))
        self._gray: dict[int, np.ndarray] = {}
        self._depth: dict[int, np.ndarray] = {}
        self._mask: dict[int, np.ndarray] = {}

    def gray(self, i: int) -> np.ndarray:
        if i not in self._gray:
            self._gray[i] = self.ep.gray(i)
        return self._gray[i]

    def depth(self, i: int) -> np.ndarray:
        if i not in self._depth:
            self._depth[i] = self.ep.depth(i)
        return self._depth[i]

    def mask(self, i: int) -> np.ndarray:
        if i not in self._mask:
            self._mask[i] = self.seg.masks(self.ep, i)
        return self._mask[i]

    def forget_before(self, i: int) -> None:
        for d in (self._gray, self._depth, self._mask):
            for k in [k for k in d if k < i]:
                del d[k]

    def ids_of(self, oid: str) -> list[int]:
        inst = self.ep.meta["instances"]
        if oid == HAND:
            return [int(k) for k, v in inst.items() if v["role"] == "hand" or v["id"] == HAND]
        return [int(k) for k, v in inst.items() if v["id"] == oid]

    def tracks3d(self, s: int, keys: list[int], pts: np.ndarray, ids: list[int], poses: list[np.ndarray]
                 ) -> tuple[np.ndarray, np.ndarray]:
        frames = [self.gray(i) for i in range(s, keys[-1] + 1)]
        tr, ok = self.tracker.track(frames, pts)
        T = len(keys)
        P = np.zeros((T, len(pts), 3))
        valid = ok[-1].copy()
        # every frame: still on the same instance (occlusion hops land elsewhere) and, where the
        # camera pose is known, no 3-D jump between frames faster than max_speed
        prev = None
        for f in range(s, keys[-1] + 1):
            pose = self.ep.poses[f] if self.ep.poses is not None else (poses[keys.index(f)] if f in keys else None)
            if pose is None:
                H, W = self.mask(f).shape
                ui = np.clip(np.round(tr[f - s, :, 0]).astype(int), 0, W - 1)
                vi = np.clip(np.round(tr[f - s, :, 1]).astype(int), 0, H - 1)
                valid &= np.isin(self.mask(f)[vi, ui], ids)
                continue
            Pf, vf = lift(tr[f - s], self.depth(f), self.ep.K, pose, self.mask(f), ids)
            valid &= vf
            if prev is not None and prev[1] == f - 1:
                valid &= np.linalg.norm(Pf - prev[0], axis=1) < self.cfg.max_speed_mps / self.ep.fps
            prev = (Pf, f)
            if f in keys:
                P[keys.index(f)] = Pf
        if valid.sum() > self.cfg.sor_neighbours:  # floating points (depth edges) at the first frame
            keep = np.zeros(len(pts), bool)
            idx = np.nonzero(valid)[0]
            keep[idx[sor(P[0][idx], self.cfg.sor_neighbours, self.cfg.sor_std)]] = True
            valid &= keep
        return P[:, valid], np.nonzero(valid)[0]

    def clip_poses(self, s: int, keys: list[int]) -> list[np.ndarray] | None:
        if self.ep.poses is not None:
            return [self.ep.poses[f] for f in keys]
        # no poses: background (mask 0) tracks → poses relative to the first clip frame
        bg = _pixels(self.mask(s), [0], self.depth(s), self.cfg.erode_px)
        if len(bg) < 20:
            return None
        pts = bg[self.rng.choice(len(bg), min(len(bg), 400), replace=False)]
        frames = [self.gray(i) for i in range(s, keys[-1] + 1)]
        tr, ok = self.tracker.track(frames, pts)
        return estimate_poses(tr[[f - s for f in keys]], ok[[f - s for f in keys]], [self.depth(f) for f in keys],
                              self.ep.K, self.rng)

    def role(self, s: int, keys: list[int], ids: list[int], poses, n_query: int, proxy_toward=None):
        """Queries (n_query, 3), their flow (n_query, T, 3), source pixels (n_query, 2) (NaN for proxies)."""
        cfg = self.cfg
        m0, d0 = self.mask(s), self.depth(s)
        pix = _pixels(m0, ids, d0, cfg.erode_px)
        if len(pix) < cfg.min_tracks:
            return None, f"role mask has {len(pix)} usable pixels"
        P0, v0 = lift(pix, d0, self.ep.K, poses[0])
        pix, P0 = pix[v0], P0[v0]
        keep = sor(P0, cfg.sor_neighbours, cfg.sor_std)
        pix, P0 = pix[keep], P0[keep]
        sel = self.rng.choice(len(pix), min(cfg.n_track, len(pix)), replace=False)
        P, _ = self.tracks3d(s, keys, pix[sel], ids, poses)
        if P.shape[1] < cfg.min_tracks:
            return None, f"{P.shape[1]} reliable tracks"
        models = multi_rigid(P, self.rng, thresh_m=cfg.rigid_thresh_m, min_frac=cfg.part_min_frac,
                             min_tracks=cfg.min_tracks)
        if not models:
            return None, "no rigid motion explains the tracks"
        P0t = P[0]
        if proxy_toward is not None:  # the hand → gripper-like pads moving with the palm (dominant part)
            if models[0][2].sum() < cfg.min_hand_tracks:
                return None, "too few rigid hand tracks"
            q0 = gripper_proxy(P0, proxy_toward, n_query, self.rng)
            flow, _, _ = apply_models(q0, P0t, models, force=0)
            return (q0, flow, np.full((n_query, 2), np.nan, np.float32), P0), None
        qi = self.rng.choice(len(pix), 2 * n_query, replace=len(pix) < 2 * n_query)
        flow, _, near = apply_models(P0[qi], P0t, models, k=cfg.k_neighbours)
        Pe = P0t[np.any(np.stack([m[2] for m in models]), 0)]
        spacing = float(np.median(np.sort(np.linalg.norm(Pe[:, None] - Pe[None], axis=2), 1)[:, 1])) if len(Pe) > 1 else 0.0
        good = np.nonzero(near < max(cfg.query_track_m, 3 * spacing))[0]  # no reliable track nearby: motion unknown
        if len(good) < 0.5 * len(qi):
            return None, "most of the role has no reliable track nearby"
        pick = good[self.rng.choice(len(good), n_query, replace=len(good) < n_query)]
        return (P0[qi][pick], flow[pick], pix[qi][pick], P0), None

    def scene(self, s: int, pose0: np.ndarray, drop_ids: list[int], centre: np.ndarray,
              extra: np.ndarray | None) -> np.ndarray:
        cfg = self.cfg
        d0, m0 = self.depth(s), self.mask(s)
        st = cfg.scene_stride
        vs, us = np.mgrid[0:d0.shape[0]:st, 0:d0.shape[1]:st]
        uv = np.stack([us.ravel(), vs.ravel()], 1).astype(np.float32)
        P, ok = lift(uv, d0, self.ep.K, pose0)
        ok &= ~np.isin(m0[vs.ravel(), us.ravel()], drop_ids)
        rgb = self.ep.rgb(s)[vs.ravel(), us.ravel()].astype(np.float32) / 255.0
        P, rgb = P[ok], rgb[ok]
        near = np.linalg.norm(P - centre, axis=1) < cfg.region_m
        P, rgb = P[near], rgb[near]
        if extra is not None:
            P = np.concatenate([P, extra])
            rgb = np.concatenate([rgb, np.tile(HAND_GREY, (len(extra), 1))])
        if len(P) == 0:
            return np.zeros((0, 6), np.float32)
        keep = sor(P, cfg.sor_neighbours, cfg.sor_std)
        P, rgb = P[keep], rgb[keep]
        idx = self.rng.choice(len(P), cfg.n_scene, replace=len(P) < cfg.n_scene)
        return np.concatenate([P[idx], rgb[idx]], 1).astype(np.float32)


def _clip_frames(path: str | os.PathLike, ep: Episode, cfg: BuildConfig) -> tuple[int, int]:
    """(frames between a clip's keyframes, frames between clip starts); the fps must put frames there."""
    dt_frames = cfg.clip_s / (cfg.horizon - 1) * ep.fps
    stride_frames = cfg.stride_s * ep.fps
    if abs(dt_frames - round(dt_frames)) > 1e-6 or abs(stride_frames - round(stride_frames)) > 1e-6:
        raise EpisodeError(f"{path}: fps {ep.fps:g} does not put frames at multiples of "
                           f"{cfg.clip_s / (cfg.horizon - 1):g} s and {cfg.stride_s:g} s")
    return int(round(dt_frames)), int(round(stride_frames))


def _roles(c: _Clipper, s: int, keys: list[int], ct: dict[str, Any], cfg: BuildConfig
           ) -> tuple[Any, Any, np.ndarray | None, str | None]:
    """The clip's target and tool tracks (`_Clipper.role`: (xyz0, flow, uv, last)) and its camera poses, or
    a reason to drop it (the fourth item)."""
    tgt_ids, tool_ids = c.ids_of(ct["target_id"]), c.ids_of(ct["tool_id"])
    if not tgt_ids or not tool_ids:
        return None, None, None, "role not in the instance table"
    poses = c.clip_poses(s, keys)
    if poses is None:
        return None, None, None, "no poses and no background to estimate them"
    tg, why = c.role(s, keys, tgt_ids, poses, cfg.n_target)
    if tg is None:
        return None, None, None, f"target: {why}"
    is_hand = ct["tool_id"] == HAND
    tl, why = c.role(s, keys, tool_ids, poses, cfg.n_tool, proxy_toward=tg[3].mean(0) if is_hand else None)
    if tl is None:
        return None, None, None, f"tool: {why}"
    return tg, tl, poses, None


def _hand_proxy(c: _Clipper, ep: Episode, s: int, poses: np.ndarray, tl: Any, is_hand: bool,
                hand_ids: list[int]) -> np.ndarray | None:
    """The gripper-like proxy that replaces the hand in the scene: the tool rows when the hand is the tool,
    else fitted to the hand's lifted pixels (None when too few)."""
    proxy = tl[0] if is_hand else None
    if not is_hand and hand_ids:
        hp = _pixels(c.mask(s), hand_ids, c.depth(s), 0)
        if len(hp) >= 20:
            H0, v = lift(hp, c.depth(s), ep.K, poses[0])
            proxy = gripper_proxy(H0[v], tl[3].mean(0), 64, c.rng) if v.sum() >= 3 else None
    return proxy


def _clip_sample(c: _Clipper, ep: Episode, cfg: BuildConfig, task: Any, s: int, keys: list[int],
                 provenance: bool) -> tuple[dict[str, Any] | None, str | None]:
    """The clip starting at frame s → (sample, None), or (None, why it is dropped)."""
    ct = clip_task(ep, task, float(ep.times[s]) + cfg.clip_s / 2)
    tg, tl, poses, why = _roles(c, s, keys, ct, cfg)
    if why is not None:
        return None, why
    is_hand = ct["tool_id"] == HAND
    flow = np.concatenate([tl[1], tg[1]]).astype(np.float32)  # (Nq, T, 3), tool rows first
    motion = float(np.linalg.norm(flow[:, -1] - flow[:, 0], axis=1).max())
    if motion < cfg.min_motion_m:
        return None, "no motion"
    hand_ids = c.ids_of(HAND)
    proxy = _hand_proxy(c, ep, s, poses, tl, is_hand, hand_ids)
    centre = np.concatenate([tl[0], tg[0]]).mean(0)
    scene = c.scene(s, poses[0], hand_ids, centre, proxy)
    if len(scene) == 0:
        return None, "empty scene"
    tgt_meta = next(v for v in ep.meta["instances"].values() if v["id"] == ct["target_id"])
    smp: dict[str, Any] = {
        "scene": scene, "tool": flow[:cfg.n_tool, 0].copy(), "target": flow[cfg.n_tool:, 0].copy(),
        "flow": flow, "text": ct["text"], "op": ct["op"], "episode": ep.name,
        "object_instance": str(tgt_meta.get("instance", ct["target_id"])),
        "camera": str(ep.meta.get("camera_mode", "unknown")), "t0_s": float(ep.times[s]),
        "split": str(ep.meta.get("split", "train"))}
    if provenance:
        smp["src_uv"] = np.concatenate([tl[2], tg[2]]).astype(np.float32)
        smp["frame"] = s
        smp["frames"] = keys
        smp["hand_rows"] = is_hand
    return smp, None


def build_episode(path: str | os.PathLike, cfg: BuildConfig, provenance: bool = False
                  ) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """One episode folder → (samples, stats). With `provenance`, each sample also carries
    `src_uv` (Nq, 2) source pixels at its first frame (NaN: gripper-proxy rows) and `frame`."""
    t_wall = time.perf_counter()
    ep = Episode.open(path)
    task = ANNOTATORS[cfg.annotator]().annotate(ep)
    dtf, sf = _clip_frames(path, ep, cfg)
    span = dtf * (cfg.horizon - 1)
    c = _Clipper(ep, cfg)
    samples: list[dict[str, Any]] = []
    stats: dict[str, Any] = {"episode": ep.name, "clips": 0, "kept": 0, "dropped": {}}

    def drop(why: str) -> None:
        key = re.sub(r"\d+", "N", why)
        stats["dropped"][key] = stats["dropped"].get(key, 0) + 1

    skip = [(float(a), float(b)) for a, b in ep.meta.get("skip") or []]  # a scripted push off course
    for s in range(0, ep.n_frames - span, sf):
        stats["clips"] += 1
        c.forget_before(s)
        if any(a < float(ep.times[s + span]) and float(ep.times[s]) < b for a, b in skip):
            drop("overlaps a perturbation (the push, not the demonstrator's motion)")
            continue
        smp, why = _clip_sample(c, ep, cfg, task, s, [s + dtf * j for j in range(cfg.horizon)], provenance)
        if smp is None:
            drop(why)
            continue
        samples.append(smp)
        stats["kept"] += 1
    ops = [o for o in cfg.snap_ops.split(",") if o]
    shift = snap_episode(samples, ops, cfg.snap_max_gap_m) if ops else None
    if shift is not None:
        stats["proxy_snapped_cm"] = round(float(np.linalg.norm(shift)) * 100, 2)
    stats["wall_s"] = round(time.perf_counter() - t_wall, 3)
    return samples, stats
