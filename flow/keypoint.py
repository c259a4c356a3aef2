"""`keypoint`: the straight-line keypoint baseline (not a learned model).

For each op it places a few hand-written keypoints (lift point, above-target
point, contact point, goal point) computed from the grounded query points and
the op's parameters alone, and moves the rigid set of manipulated queries along
straight segments between them over the T frames of the horizon (pour adds a
tilt about the lip at the last frame). It is the comparison baseline for the
flow model and the default motion source until the shipped checkpoint lands.
Frames: world, metres; the robot base is at the origin.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from flow.base import HORIZON, FlowPredictor, FlowQuery, register_flow


def _polyline(n_frames: int, keypoints: list[np.ndarray]) -> np.ndarray:
    """Keypoints (each (3,)) → (T, 3): one frame per keypoint when counts match, else equal arc steps."""
    k = np.stack([np.asarray(p, dtype=float) for p in keypoints])
    if len(k) == n_frames:  # one frame per keypoint: no corner cutting
        return k.copy()
    seg = np.linalg.norm(np.diff(k, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] < 1e-9:
        return np.repeat(k[:1], n_frames, axis=0)
    u = np.linspace(0.0, s[-1], n_frames)
    return np.stack([np.interp(u, s, k[:, d]) for d in range(3)], axis=1)


def support_height(target: np.ndarray) -> tuple[float, bool]:
    """Where a placed object's bottom should go on `target` (N, 3): its top, or its floor if hollow.

    → (z, hollow). A container shows a rim much higher than the points near its centre.
    """
    top = float(np.percentile(target[:, 2], 95))
    c = target[:, :2].mean(axis=0)
    r = np.linalg.norm(target[:, :2] - c, axis=1)
    centre = target[r < 0.4 * max(float(np.percentile(r, 90)), 1e-3)]
    if len(centre) >= 5:
        floor = float(np.percentile(centre[:, 2], 20))
        if top - floor > 0.02:
            return floor, True
    return top, False


def _toward_robot(c: np.ndarray) -> np.ndarray:
    """Unit horizontal vector from a point toward the robot base."""
    v = np.array([-c[0], -c[1], 0.0])
    n = np.linalg.norm(v)
    return v / n if n > 1e-6 else np.array([-1.0, 0.0, 0.0])


DIRECTIONS = {"away_from_robot": None, "toward_robot": None, "left": np.array([0.0, 1.0, 0.0]),
              "right": np.array([0.0, -1.0, 0.0])}


@register_flow("keypoint")
class KeypointFlow(FlowPredictor):
    name = "keypoint"

    def __init__(self, horizon: int = HORIZON, carry_clearance_m: float = 0.06) -> None:
        self.horizon = horizon
        self.clearance = carry_clearance_m

    def plan(self, q: FlowQuery) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """→ tool path (T, 3), target path (T, 3) as translations, and per-frame tool rotations (T, 3, 3)."""
        T, p = self.horizon, q.params
        tool, tgt = q.tool, q.target
        ct, cg = tool.mean(0), tgt.mean(0)
        top, bottom = float(np.percentile(tgt[:, 2], 95)), float(tool[:, 2].min())
        zero = np.zeros(3)
        still = np.zeros((T, 3))
        rot = np.repeat(np.eye(3)[None], T, axis=0)
        if q.op == "pickup":
            path = _polyline(T, [zero, np.array([0.0, 0.0, float(p.get("height_m", 0.15))])])
            return path, path, rot
        if q.op == "place":
            carry = max(top + self.clearance, bottom + 0.03) - bottom
            d = np.array([cg[0] - ct[0], cg[1] - ct[1], 0.0])
            goal_z, hollow = support_height(tgt)  # on top of a plate, onto the floor of a bowl
            kps = [zero, [0, 0, carry], d + [0, 0, carry], d + [0, 0, goal_z + (0.015 if hollow else 0.012) - bottom]]
            return _polyline(T, kps), still, rot
        if q.op in ("open", "pull", "close"):
            u = _toward_robot(cg) * (-1.0 if q.op == "close" else 1.0)
            dist = float(p.get("distance_m", 0.15))
            path = _polyline(T, [zero, u * dist])
            return path, path, rot
        if q.op == "push":
            name = p.get("direction", "away_from_robot")
            u = DIRECTIONS.get(name)
            if u is None:
                u = _toward_robot(cg) * (1.0 if name == "toward_robot" else -1.0)
            half = float(np.max(np.abs((tgt - cg) @ u)))
            contact = cg - u * (half + 0.02)
            contact[2] = max(float(np.percentile(tgt[:, 2], 40)), 0.02)
            dist = float(p.get("distance_m", 0.1))
            above = contact + [0, 0, 0.08]
            kps = [zero, above - ct, contact - ct, contact + u * dist - ct]
            return _polyline(T, kps), np.stack([zero, zero, zero, u * dist])[:T], rot
        if q.op == "press":
            pad = float(tool[:, 2].min())
            dz = top - pad
            kps = [zero, [cg[0] - ct[0], cg[1] - ct[1], dz + 0.05], [cg[0] - ct[0], cg[1] - ct[1], dz + 0.005],
                   [cg[0] - ct[0], cg[1] - ct[1], dz - 0.015]]
            return _polyline(T, kps), still, rot
        if q.op == "cut":
            tip = float(tool[:, 2].min())
            fruit_bottom = float(tgt[:, 2].min())
            d = np.array([cg[0] - ct[0], cg[1] - ct[1], 0.0])
            kps = [zero, d + [0, 0, top + 0.04 - tip], d + [0, 0, (top + fruit_bottom) / 2 - tip],
                   d + [0, 0, fruit_bottom - 0.005 - tip]]
            return _polyline(T, kps), still, rot
        if q.op == "hang_on":
            peg = tgt[np.argmax(tgt @ np.r_[_toward_robot(cg)[:2], 0.0] + 0.5 * tgt[:, 2])]  # peg tip
            u = _toward_robot(cg)
            d = peg - ct
            kps = [zero, d + u * 0.08 + [0, 0, 0.03], d + [0, 0, 0.03], d - u * 0.03 - [0, 0, 0.0]]
            return _polyline(T, kps), still, rot
        if q.op == "pour":
            angle = np.radians(float(p.get("angle_deg", 110.0)))
            above = np.array([cg[0], cg[1], top + 0.08 + (ct[2] - bottom)])
            side = _toward_robot(cg)
            d = above + side * 0.03 - ct
            kps = [zero, d * 0.5 + [0, 0, 0.05], d, d]
            axis = np.cross([0.0, 0.0, 1.0], -side)  # tilt the mouth toward the target
            rot[-1] = Rotation.from_rotvec(axis / np.linalg.norm(axis) * angle).as_matrix()
            rot[-2] = Rotation.from_rotvec(axis / np.linalg.norm(axis) * angle * 0.5).as_matrix()
            return _polyline(T, kps), still, rot
        if q.op == "grasp":
            return still, still, rot
        raise ValueError(f"the keypoint baseline has no keypoints for op `{q.op}`")

    def predict(self, query: FlowQuery, seed: int = 0) -> np.ndarray:
        tool_path, tgt_path, rot = self.plan(query)  # (T, 3), (T, 3), (T, 3, 3)
        ct = query.tool.mean(0)
        rel = query.tool - ct  # rotate the tool set about its own centroid
        tool = np.stack([ct + tool_path[t] + rel @ rot[t].T for t in range(self.horizon)], axis=1)
        target = query.target[:, None, :] + tgt_path[None]
        return np.concatenate([tool, target], axis=0).astype(np.float32)  # (Nq, T, 3)
