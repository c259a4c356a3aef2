"""Step 2 of the data pipeline — masks and 2D point tracking (pluggable).

Segmenter: `masks(ep, i) -> (H, W) uint8` instance ids (values as in
meta["instances"]). `given` reads the episode's mask/ folder; a SAM-style
segmenter registers under another name and may fill the same ids from the
instance texts.

Tracker: `track(frames, pts) -> (tracks (T, N, 2), ok (T, N))` for N query
pixels of frames[0] through the list of grey frames. `lk` is OpenCV pyramidal
Lucas–Kanade with a per-step forward–backward check: every step is tracked
forward and back, and a point whose round trip misses by more than
`fb_thresh_px` (or whose LK status fails) is dropped from then on. A
CoTracker-style tracker plugs in by registering a class with the same method.
"""
from __future__ import annotations

from typing import Callable, Sequence

import cv2
import numpy as np

from bridgeact.flow.data.format import Episode


class Segmenter:
    name = "base"

    def masks(self, ep: Episode, i: int) -> np.ndarray:
        raise NotImplementedError


class GivenMasks(Segmenter):
    name = "given"

    def masks(self, ep: Episode, i: int) -> np.ndarray:
        return ep.mask(i)


class Tracker:
    name = "base"

    def track(self, frames: Sequence[np.ndarray], pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError


class LKTracker(Tracker):
    name = "lk"

    def __init__(self, win: int = 15, levels: int = 3, fb_thresh_px: float = 0.5, min_eig: float = 1e-3) -> None:
        if win < 3 or win % 2 == 0:
            raise ValueError(f"`win` must be an odd number ≥ 3, got {win}")
        self.params = dict(winSize=(win, win), maxLevel=levels, minEigThreshold=min_eig,
                           criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.01))
        self.fb = fb_thresh_px

    def track(self, frames: Sequence[np.ndarray], pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        T, N = len(frames), len(pts)
        tracks = np.zeros((T, N, 2), np.float32)
        ok = np.zeros((T, N), bool)
        tracks[0] = pts
        ok[0] = True
        cur = pts.astype(np.float32).reshape(-1, 1, 2)
        alive = np.ones(N, bool)
        for t in range(1, T):
            if not alive.any():
                break
            nxt, st, _ = cv2.calcOpticalFlowPyrLK(frames[t - 1], frames[t], cur, None, **self.params)
            back, st2, _ = cv2.calcOpticalFlowPyrLK(frames[t], frames[t - 1], nxt, None, **self.params)
            err = np.linalg.norm(back.reshape(-1, 2) - cur.reshape(-1, 2), axis=1)
            H, W = frames[t].shape[:2]
            q = nxt.reshape(-1, 2)
            inside = (q[:, 0] >= 0) & (q[:, 0] <= W - 1) & (q[:, 1] >= 0) & (q[:, 1] <= H - 1)
            alive &= (st.reshape(-1) == 1) & (st2.reshape(-1) == 1) & (err < self.fb) & inside
            tracks[t] = q
            ok[t] = alive
            cur = nxt
        return tracks, ok


SEGMENTERS: dict[str, Callable[..., Segmenter]] = {"given": GivenMasks}
TRACKERS: dict[str, Callable[..., Tracker]] = {"lk": LKTracker}


def register_tracker(name: str, factory: Callable[..., Tracker]) -> None:
    TRACKERS[name] = factory


def register_segmenter(name: str, factory: Callable[..., Segmenter]) -> None:
    SEGMENTERS[name] = factory
