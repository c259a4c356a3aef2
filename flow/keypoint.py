"""`keypoint`: the straight-line keypoint baseline (not a learned model).

For each op it places a few hand-written keypoints (lift point, above-target
point, goal point) computed from the grounded query points alone, and moves
the rigid set of manipulated queries along straight segments between them
over the T frames of the horizon. It is the comparison baseline for the flow
model and the default motion source until the shipped checkpoint lands.
"""
from __future__ import annotations

import numpy as np

from flow.base import HORIZON, FlowPredictor, FlowQuery, register_flow


def _polyline(n_frames: int, keypoints: list[np.ndarray]) -> np.ndarray:
    """Resample the polyline through `keypoints` (each (3,)) at n_frames equal arc steps → (T, 3)."""
    k = np.stack(keypoints)
    if len(k) == n_frames:  # one frame per keypoint: no corner cutting
        return k.copy()
    seg = np.linalg.norm(np.diff(k, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] < 1e-9:
        return np.repeat(k[:1], n_frames, axis=0)
    u = np.linspace(0.0, s[-1], n_frames)
    return np.stack([np.interp(u, s, k[:, d]) for d in range(3)], axis=1)


@register_flow("keypoint")
class KeypointFlow(FlowPredictor):
    name = "keypoint"

    def __init__(self, horizon: int = HORIZON, carry_clearance_m: float = 0.06) -> None:
        self.horizon = horizon
        self.clearance = carry_clearance_m

    def offsets(self, q: FlowQuery) -> tuple[np.ndarray, np.ndarray]:
        """→ (T, 3) translation of the moving set, and the bool mask (Nq,) of moving rows."""
        nt, ng = len(q.tool), len(q.target)
        T = self.horizon
        if q.op == "pickup":
            h = float(q.params.get("height_m", 0.15))
            path = _polyline(T, [np.zeros(3), np.array([0.0, 0.0, h])])
            return path, np.ones(nt + ng, bool)
        if q.op == "place":
            tool, tgt = q.tool, q.target
            top = float(np.percentile(tgt[:, 2], 95))
            bottom = float(tool[:, 2].min())
            c_tool, c_tgt = tool.mean(0), tgt.mean(0)
            carry = max(top + self.clearance, bottom + 0.03) - bottom
            goal_dz = top + 0.012 - bottom
            d_xy = np.array([c_tgt[0] - c_tool[0], c_tgt[1] - c_tool[1], 0.0])
            kps = [np.zeros(3), np.array([0, 0, carry]), d_xy + [0, 0, carry], d_xy + [0, 0, goal_dz]]
            moving = np.zeros(nt + ng, bool)
            moving[:nt] = True
            return _polyline(T, kps), moving
        raise ValueError(f"the keypoint baseline has no keypoints for op `{q.op}` yet")

    def predict(self, query: FlowQuery, seed: int = 0) -> np.ndarray:
        path, moving = self.offsets(query)  # (T, 3), (Nq,)
        q0 = query.queries  # (Nq, 3)
        flow = np.repeat(q0[:, None, :], self.horizon, axis=1)  # (Nq, T, 3)
        flow[moving] += path[None, :, :]
        return flow.astype(np.float32)
