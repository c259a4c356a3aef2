"""Grounder interface and registry.

A grounder turns one RGB-D observation and a text prompt into a 3D region of
the scene (world frame). `oracle` reads the simulator's segmentation labels
(privileged; for data generation and upper bounds only): at run time through its
own channel, since the observations a policy gets carry no `seg` or `labels`.

Shapes and frames:
  rgb    (H, W, 3) uint8
  depth  (H, W) float32, metres along the camera z axis
  seg    (H, W) int32 simulator labels — None in a policy's observation; only `oracle` reads them
  K      (3, 3) pinhole intrinsics
  T_world_cam (4, 4) camera pose, OpenCV convention (x right, y down, z forward)
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bridgeact.grounding.registry import GROUNDERS, register_grounder  # noqa: F401  (the grounders' registry)


@dataclass
class Observation:
    rgb: np.ndarray
    depth: np.ndarray
    K: np.ndarray
    T_world_cam: np.ndarray
    sim_time_s: float = 0.0
    seg: np.ndarray | None = None  # privileged: the world's frames (data engine) only, None for a policy
    # Pixels of the robot's own body (H, W) bool: what a self-filter computes from the URDF
    # at the measured joints (cf. ROS robot_self_filter). Not privileged: the robot knows itself.
    self_mask: np.ndarray | None = None
    labels: dict[int, str] | None = None  # privileged: seg value → "<object id>" or "<id>/<part>"
    # The frame this one was cut from (depth masked to a neighbourhood, say): the same camera image, so a
    # privileged channel that knows the original's segmentation knows this one's. Not privileged itself.
    derived_from: "Observation | None" = None

    def points(self, mask: np.ndarray | None = None, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """Back-project valid depth pixels → world points (N, 3) and colours (N, 3) in [0, 1]."""
        H, W = self.depth.shape
        vs, us = np.mgrid[0:H:stride, 0:W:stride]
        d = self.depth[vs, us]
        ok = np.isfinite(d) & (d > 0)
        if mask is not None:
            ok &= mask[vs, us]
        u, v, z = us[ok].astype(np.float64), vs[ok].astype(np.float64), d[ok].astype(np.float64)
        fx, fy, cx, cy = self.K[0, 0], self.K[1, 1], self.K[0, 2], self.K[1, 2]
        p_cam = np.stack([(u - cx) * z / fx, (v - cy) * z / fy, z], axis=1)  # (N, 3) camera frame
        p_world = p_cam @ self.T_world_cam[:3, :3].T + self.T_world_cam[:3, 3]
        rgb = self.rgb[vs, us][ok].astype(np.float32) / 255.0
        return p_world.astype(np.float32), rgb

    def scene_cloud(self, n: int = 2048, seed: int = 0, centre: np.ndarray | None = None,
                    radius_m: float | None = None, exclude_self: bool = False,
                    extra: np.ndarray | None = None, extra_rgb: tuple[float, float, float] = (0.6, 0.6, 0.62)
                    ) -> np.ndarray:
        """(n, 6) xyz+rgb subsample of the view (world frame).

        Optionally only within `radius_m` of `centre`, without the robot's own pixels
        (`self_mask`), and with `extra` (M, 3) points appended in colour `extra_rgb` —
        how the data engine builds training scenes (interaction region, the hand replaced
        by a gripper-like proxy), so a model sees the same kind of cloud at run time.
        """
        keep = ~self.self_mask if (exclude_self and self.self_mask is not None) else None
        p, c = self.points(keep, stride=2)
        if centre is not None and radius_m is not None:
            near = np.linalg.norm(p - np.asarray(centre, np.float32), axis=1) < radius_m
            p, c = p[near], c[near]
        if extra is not None and len(extra):
            p = np.concatenate([p, np.asarray(extra, np.float32)])
            c = np.concatenate([c, np.tile(np.asarray(extra_rgb, np.float32), (len(extra), 1))])
        rng = np.random.default_rng(seed)
        idx = rng.choice(len(p), size=n, replace=len(p) < n) if len(p) else np.zeros(0, int)
        return np.concatenate([p[idx], c[idx]], axis=1) if len(p) else np.zeros((0, 6), np.float32)


@dataclass
class Region:
    """A grounded region: world points of the object (or part) the text names."""

    object_id: str
    part: str | None
    points: np.ndarray  # (N, 3) world
    colors: np.ndarray  # (N, 3) in [0, 1]
    mask: np.ndarray  # (H, W) bool
    score: float = 1.0
    recovered: bool = False  # True when found by the fallback (object-level) prompt
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def centroid(self) -> np.ndarray:
        return self.points.mean(axis=0)


class GroundingError(RuntimeError):
    pass


class Grounder:
    """`privileged`: reads the simulator's segmentation (the `oracle`); the executor hands such a grounder
    the frames' segmentation as `segmentation(obs) → (seg, labels)` — the observations skills get carry none."""

    name = "base"
    privileged = False

    def ground(self, obs: Observation, object_id: str, text: str, part: str | None = None) -> Region:
        """Find `text` (e.g. "red cup", part "handle") in `obs`; `object_id` is the plan's id."""
        raise NotImplementedError


def make_grounder(name: str, **kwargs: Any) -> Grounder:
    """A registered grounder by name; UnknownName (a KeyError) naming the known ones otherwise."""
    return GROUNDERS.make(name, **kwargs)
