"""On-disk RGB-D episode format (docs/data-format.md) — reader and writer.

An episode is one video from one camera:

  EPISODE/
    meta.json                 task, roles, instances, split, fps, camera mode
    cameras.json              K (3x3), T_world_cam per frame (or null), timestamps
    rgb/000000.jpg|png        colour, 8-bit
    depth/000000.png          16-bit, millimetres along the optical axis, 0 = no return
    mask/000000.png           8-bit instance ids (0 = background), ids listed in meta["instances"]
    gt/                       optional, privileged (simulator only; used by `data check`)
      part/000000.png         8-bit rigid-part ids (0 = static background)
      poses.npz               part_pose (F, P+1, 4, 4) world pose of every part per frame

Nothing here imports the simulator; the recorder (runtime/record.py) and a
user's own converter both write this format through `EpisodeWriter`.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

FORMAT = "bridgeact-episode/1"
ROLES = ("tool", "target", "hand", "other")


class EpisodeError(ValueError):
    pass


def _frame_name(i: int, ext: str) -> str:
    return f"{i:06d}{ext}"


class EpisodeWriter:
    """Write an episode frame by frame; `close(meta)` writes meta.json and cameras.json."""

    def __init__(self, root: str | os.PathLike, rgb_ext: str = ".jpg", jpeg_quality: int = 95,
                 with_gt: bool = False) -> None:
        if rgb_ext not in (".jpg", ".png"):
            raise EpisodeError(f"rgb_ext must be .jpg or .png, got {rgb_ext!r}")
        self.root = Path(root)
        self.rgb_ext, self.q = rgb_ext, int(jpeg_quality)
        dirs = ["rgb", "depth", "mask"] + (["gt/part"] if with_gt else [])
        for d in dirs:
            (self.root / d).mkdir(parents=True, exist_ok=True)
        self.with_gt = with_gt
        self.K: np.ndarray | None = None
        self.poses: list[np.ndarray] = []
        self.times: list[float] = []
        self.part_poses: list[np.ndarray] = []
        self.n = 0

    def add(self, rgb: np.ndarray, depth_m: np.ndarray, mask: np.ndarray, K: np.ndarray,
            T_world_cam: np.ndarray | None, t_s: float, part: np.ndarray | None = None,
            part_pose: np.ndarray | None = None) -> None:
        i = self.n
        bgr = np.ascontiguousarray(rgb[..., ::-1])
        params = [cv2.IMWRITE_JPEG_QUALITY, self.q] if self.rgb_ext == ".jpg" else [cv2.IMWRITE_PNG_COMPRESSION, 1]
        cv2.imwrite(str(self.root / "rgb" / _frame_name(i, self.rgb_ext)), bgr, params)
        d = np.where(np.isfinite(depth_m) & (depth_m > 0), depth_m * 1000.0, 0.0)
        cv2.imwrite(str(self.root / "depth" / _frame_name(i, ".png")),
                    np.clip(np.round(d), 0, 65535).astype(np.uint16), [cv2.IMWRITE_PNG_COMPRESSION, 1])
        cv2.imwrite(str(self.root / "mask" / _frame_name(i, ".png")), mask.astype(np.uint8),
                    [cv2.IMWRITE_PNG_COMPRESSION, 1])
        if self.K is None:
            self.K = np.asarray(K, float)
        if T_world_cam is not None:
            self.poses.append(np.asarray(T_world_cam, float))
        self.times.append(float(t_s))
        if self.with_gt:
            if part is None or part_pose is None:
                raise EpisodeError("with_gt=True needs part and part_pose for every frame")
            cv2.imwrite(str(self.root / "gt" / "part" / _frame_name(i, ".png")), part.astype(np.uint8),
                        [cv2.IMWRITE_PNG_COMPRESSION, 1])
            self.part_poses.append(np.asarray(part_pose, np.float32))
        self.n += 1

    def close(self, meta: dict[str, Any], gt_extra: dict[str, Any] | None = None) -> None:
        if self.n == 0:
            raise EpisodeError("an episode needs at least one frame")
        if self.poses and len(self.poses) != self.n:
            raise EpisodeError("give T_world_cam for every frame or for none")
        cams = {"K": self.K.tolist(), "T_world_cam": [T.tolist() for T in self.poses] if self.poses else None,
                "timestamps_s": self.times, "pose_convention": "opencv (x right, y down, z forward), camera→world"}
        with open(self.root / "cameras.json", "w") as f:
            json.dump(cams, f)
        meta = {"format": FORMAT, "n_frames": self.n, "rgb_ext": self.rgb_ext, "depth_scale_m": 0.001, **meta}
        validate_meta(meta, str(self.root))
        with open(self.root / "meta.json", "w") as f:
            json.dump(meta, f, indent=1)
        if self.with_gt:
            n = max(len(x) for x in self.part_poses)  # parts may be added mid-episode: pad with identity
            pp = np.tile(np.eye(4, dtype=np.float32), (len(self.part_poses), n, 1, 1))
            for i, x in enumerate(self.part_poses):
                pp[i, :len(x)] = x
            np.savez_compressed(self.root / "gt" / "poses.npz", part_pose=pp,
                                **(gt_extra or {}))


def validate_meta(meta: dict[str, Any], where: str = "meta.json") -> None:
    need = ("episode", "op", "fps", "n_frames", "instances", "tool", "target")
    for k in need:
        if k not in meta:
            raise EpisodeError(f"{where}: meta.json lacks `{k}` (see docs/data-format.md)")
    if float(meta["fps"]) <= 0:
        raise EpisodeError(f"{where}: fps must be > 0, got {meta['fps']}")
    roles = {}
    for k, v in meta["instances"].items():
        if not str(k).isdigit() or not 1 <= int(k) <= 255:
            raise EpisodeError(f"{where}: instance key {k!r} must be a mask value 1..255")
        if v.get("role") not in ROLES:
            raise EpisodeError(f"{where}: instance {k} role must be one of {ROLES}, got {v.get('role')!r}")
        roles.setdefault(v["role"], []).append(int(k))
    if "target" not in roles:
        raise EpisodeError(f"{where}: no instance has role `target`")
    if "tool" not in roles and "hand" not in roles:
        raise EpisodeError(f"{where}: no instance has role `tool` or `hand` (single-object ops use the hand)")


@dataclass
class Episode:
    """Lazy reader of one episode folder."""

    root: Path
    meta: dict[str, Any]
    K: np.ndarray
    poses: np.ndarray | None  # (F, 4, 4) or None
    times: np.ndarray
    _cache: dict[tuple[str, int], np.ndarray] = field(default_factory=dict, repr=False)

    @classmethod
    def open(cls, root: str | os.PathLike) -> "Episode":
        root = Path(root)
        try:
            with open(root / "meta.json") as f:
                meta = json.load(f)
            with open(root / "cameras.json") as f:
                cams = json.load(f)
        except FileNotFoundError as e:
            raise EpisodeError(f"{root}: not an episode folder ({e.filename} missing; see docs/data-format.md)") from None
        validate_meta(meta, str(root))
        poses = np.asarray(cams["T_world_cam"], float) if cams.get("T_world_cam") else None
        n = int(meta["n_frames"])
        times = np.asarray(cams.get("timestamps_s") or np.arange(n) / float(meta["fps"]), float)
        if poses is not None and len(poses) != n:
            raise EpisodeError(f"{root}: {len(poses)} camera poses for {n} frames")
        return cls(root, meta, np.asarray(cams["K"], float), poses, times)

    @property
    def name(self) -> str:
        return str(self.meta["episode"])

    @property
    def n_frames(self) -> int:
        return int(self.meta["n_frames"])

    @property
    def fps(self) -> float:
        return float(self.meta["fps"])

    @property
    def has_gt(self) -> bool:
        return (self.root / "gt" / "poses.npz").exists()

    def role_ids(self, role: str) -> list[int]:
        return sorted(int(k) for k, v in self.meta["instances"].items() if v["role"] == role)

    def rgb(self, i: int) -> np.ndarray:
        img = cv2.imread(str(self.root / "rgb" / _frame_name(i, self.meta.get("rgb_ext", ".jpg"))), cv2.IMREAD_COLOR)
        if img is None:
            raise EpisodeError(f"{self.root}: rgb frame {i} missing")
        return img[..., ::-1].copy()

    def gray(self, i: int) -> np.ndarray:
        key = ("gray", i)
        if key not in self._cache:
            self._cache[key] = cv2.cvtColor(self.rgb(i)[..., ::-1], cv2.COLOR_BGR2GRAY)
        return self._cache[key]

    def depth(self, i: int) -> np.ndarray:
        d = cv2.imread(str(self.root / "depth" / _frame_name(i, ".png")), cv2.IMREAD_UNCHANGED)
        if d is None:
            raise EpisodeError(f"{self.root}: depth frame {i} missing")
        return d.astype(np.float32) * float(self.meta.get("depth_scale_m", 0.001))

    def mask(self, i: int) -> np.ndarray:
        m = cv2.imread(str(self.root / "mask" / _frame_name(i, ".png")), cv2.IMREAD_UNCHANGED)
        if m is None:
            raise EpisodeError(f"{self.root}: mask frame {i} missing")
        return m

    def pose(self, i: int) -> np.ndarray | None:
        return None if self.poses is None else self.poses[i]

    # privileged ground truth
    def gt_part(self, i: int) -> np.ndarray:
        return cv2.imread(str(self.root / "gt" / "part" / _frame_name(i, ".png")), cv2.IMREAD_UNCHANGED)

    def gt_poses(self) -> dict[str, np.ndarray]:
        with np.load(self.root / "gt" / "poses.npz") as z:
            return {k: z[k] for k in z.files}


def list_episodes(root: str | os.PathLike) -> list[Path]:
    """Episode folders under `root` (itself, or any depth below), sorted by path."""
    root = Path(root)
    if (root / "meta.json").exists():
        return [root]
    out = sorted(p.parent for p in root.rglob("meta.json"))
    if not out:
        raise EpisodeError(f"{root}: no episode folders (meta.json) found")
    return out
