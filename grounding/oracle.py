"""`oracle` grounder: the simulator's segmentation labels (privileged).

Named for what it is: an upper bound and the data engine's annotator, never
the default for a policy that claims to see only what a robot sees. In a run the
observations carry no segmentation; the executor hands this grounder its own
channel (`segmentation(obs) → (seg, labels)`, runtime.interface.Segmentation).
Without one it reads `obs.seg` / `obs.labels` (a world-side frame: data engine, eval).
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from bridgeact.grounding.base import Grounder, GroundingError, Observation, Region

SegmentationOf = Callable[[Observation], "tuple[np.ndarray, dict[int, str]]"]


class OracleGrounder(Grounder):
    name = "oracle"
    privileged = True

    def __init__(self, min_points: int = 15, segmentation: SegmentationOf | None = None) -> None:
        self.min_points = min_points
        self.segmentation = segmentation

    def _labelled(self, obs: Observation) -> tuple[np.ndarray, dict[int, str]]:
        if self.segmentation is not None:
            return self.segmentation(obs)
        if obs.seg is None or obs.labels is None:
            raise GroundingError("the oracle grounder needs simulator segmentation labels")
        return obs.seg, obs.labels

    def _mask(self, obs: Observation, label: str, prefix: bool) -> np.ndarray:
        seg, labels = self._labelled(obs)
        vals = [v for v, name in labels.items()
                if name == label or (prefix and name.startswith(label + "/"))]
        return np.isin(seg, vals) if vals else np.zeros(seg.shape, bool)

    def ground(self, obs: Observation, object_id: str, text: str, part: str | None = None) -> Region:
        recovered = False
        if part:
            mask = self._mask(obs, f"{object_id}/{part}", prefix=False)
            if mask.sum() < self.min_points:  # one-step recovery: part-level → object-level
                mask, recovered = self._mask(obs, object_id, prefix=True), True
        else:
            mask = self._mask(obs, object_id, prefix=True)
        pts, rgb = obs.points(mask)
        if len(pts) < self.min_points:
            raise GroundingError(f"`{text}` ({object_id}) is not visible: {len(pts)} points")
        return Region(object_id, None if recovered else part, pts, rgb, mask, 1.0, recovered)
