"""Step 3 of the data pipeline — lifting 2D tracks to 3D and cleaning them.

- `lift`: pixel + depth + K + T_world_cam → world points (camera motion is removed
  by the per-frame pose; without poses see `estimate_poses`);
- `local_rigid_flow`: the motion of any query point from the reliable tracks
  around it — a weighted Kabsch fit on its k nearest tracks per frame, with one
  robust re-weighting — so queries on texture-poor surfaces still move right,
  articulated parts follow their own neighbours, and depth noise averages out;
- `gripper_proxy`: the hand approximated as a gripper-like point set (two finger
  pads at the hand's contact region, as the runtime's `gripper_points`);
- `sor`: open3d statistical outlier removal;
- `estimate_poses`: camera poses relative to a clip's first frame from
  background tracks when the recording has none (RANSAC Kabsch).
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from bridgeact.geometry.rigid import kabsch_batched


def lift(uv: np.ndarray, depth: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray,
         mask: np.ndarray | None = None, inst: int | Sequence[int] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(N, 2) pixels → (N, 3) world points, valid (N,) (depth > 0, and in `inst`'s mask if given)."""
    H, W = depth.shape
    ui = np.clip(np.round(uv[:, 0]).astype(int), 0, W - 1)
    vi = np.clip(np.round(uv[:, 1]).astype(int), 0, H - 1)
    z = depth[vi, ui].astype(np.float64)
    ok = z > 0
    if mask is not None and inst is not None:
        ok &= np.isin(mask[vi, ui], np.atleast_1d(inst))
    x = (uv[:, 0] - K[0, 2]) * z / K[0, 0]
    y = (uv[:, 1] - K[1, 2]) * z / K[1, 1]
    pc = np.stack([x, y, z], 1)
    return pc @ T_world_cam[:3, :3].T + T_world_cam[:3, 3], ok


def local_rigid_flow(q0: np.ndarray, P: np.ndarray, k: int = 10, sigma_m: float = 0.02,
                     max_dist_m: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """Queries q0 (Nq, 3) moved by the tracks P (T, Nk, 3) (P[0] at the same time as q0).

    → flow (Nq, T, 3) with flow[:, 0] = q0, ok (Nq,) (enough tracks within max_dist_m)."""
    T, Nk, _ = P.shape
    k = min(k, Nk)
    d = np.linalg.norm(q0[:, None] - P[0][None], axis=2)  # (Nq, Nk)
    nbr = np.argsort(d, axis=1)[:, :k]
    dn = np.take_along_axis(d, nbr, 1)
    ok = (dn < max_dist_m).sum(1) >= min(4, k)
    w0 = np.exp(-0.5 * (dn / sigma_m) ** 2) * (dn < max_dist_m) + 1e-9
    flow = np.repeat(q0[:, None], T, 1).astype(np.float64)
    A = P[0][nbr]  # (Nq, k, 3)
    for t in range(1, T):
        B = P[t][nbr]
        w = w0
        for _ in range(2):  # fit, then down-weight tracks that disagree with the fit
            R, tr = kabsch_batched(A, B, w)
            res = np.linalg.norm(np.einsum("qij,qkj->qki", R, A) + tr[:, None] - B, axis=2)
            med = np.median(res, axis=1, keepdims=True)
            w = w0 * (res <= np.maximum(3 * med, 0.003))
        flow[:, t] = np.einsum("qij,qj->qi", R, q0) + tr
    return flow, ok


def rigid_ransac(A: np.ndarray, B: np.ndarray, rng: np.random.Generator, iters: int = 64,
                 thresh_m: float = 0.005) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Robust rigid fit A → B (N, 3): R, t, inlier mask."""
    n = len(A)
    best = np.zeros(n, bool)
    if n < 3:
        return np.eye(3), np.zeros(3), best
    idx = np.stack([rng.choice(n, 3, replace=False) for _ in range(iters)])
    R, t = kabsch_batched(A[idx], B[idx])
    res = np.linalg.norm(np.einsum("mij,nj->mni", R, A) + t[:, None] - B[None], axis=2)
    inl = res < thresh_m
    best = inl[int(np.argmax(inl.sum(1)))]
    if best.sum() >= 3:
        R1, t1 = kabsch_batched(A[best], B[best])
        return R1, t1, best
    return np.eye(3), np.zeros(3), best


def sor(points: np.ndarray, nb: int = 16, std: float = 2.0) -> np.ndarray:
    """Indices of the inliers of open3d's statistical outlier removal."""
    if len(points) <= nb:
        return np.arange(len(points))
    import open3d as o3d

    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, np.float64)))
    _, idx = pc.remove_statistical_outlier(nb_neighbors=nb, std_ratio=std)
    return np.asarray(idx, int)


def gripper_proxy(hand: np.ndarray, toward: np.ndarray, n: int, rng: np.random.Generator,
                  region_m: float = 0.05) -> np.ndarray:
    """n points on two finger pads at the part of the hand nearest `toward` (the target).

    The pads lie ± half the region's extent along its principal axis (the closing
    axis), each a 16 × 20 mm patch — the same shape as the runtime's gripper points."""
    d = np.linalg.norm(hand - toward, axis=1)
    near = hand[np.linalg.norm(hand - hand[np.argmin(d)], axis=1) < region_m]
    c = near.mean(0)
    if len(near) >= 3:
        _, _, Vt = np.linalg.svd(near - c, full_matrices=False)
        a, b2 = Vt[0], Vt[1]
    else:
        a, b2 = np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])
    c3 = np.cross(a, b2)
    half = float(np.clip(1.7 * np.std((near - c) @ a), 0.004, 0.04))
    side = np.where(np.arange(n) % 2 == 0, half, -half)
    u, v = rng.uniform(-0.008, 0.008, n), rng.uniform(-0.01, 0.01, n)
    return c + side[:, None] * a + u[:, None] * b2 + v[:, None] * c3


def estimate_poses(frames_uv: np.ndarray, ok: np.ndarray, depths: list[np.ndarray], K: np.ndarray,
                   rng: np.random.Generator) -> list[np.ndarray]:
    """Camera poses of keyframes relative to keyframe 0 (world = camera 0 frame) from static
    background tracks frames_uv (T, N, 2) valid `ok` (T, N)."""
    I = np.eye(4)
    P0, v0 = lift(frames_uv[0], depths[0], K, I)
    out = [I]
    for t in range(1, len(depths)):
        Pt, vt = lift(frames_uv[t], depths[t], K, I)
        sel = ok[t] & v0 & vt
        R, tr, _ = rigid_ransac(Pt[sel], P0[sel], rng, thresh_m=0.01)
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, tr
        out.append(T)
    return out



def _traj_fit(P: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rigid transforms frame 0 → t (t = 1..T-1) from tracks `idx` (…, m): R (…, T-1, 3, 3), t (…, T-1, 3)."""
    A = P[0][idx]  # (..., m, 3)
    Rs, ts = [], []
    for t in range(1, len(P)):
        R, tr = kabsch_batched(A, P[t][idx])
        Rs.append(R)
        ts.append(tr)
    return np.stack(Rs, -3), np.stack(ts, -2)


def _traj_residual(P: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Max over frames of |R_t p0 + t_t − p_t| for every track: (..., N)."""
    pred = np.einsum("...tij,nj->...tni", R, P[0]) + t[..., None, :]
    return np.linalg.norm(pred - P[1:], axis=-1).max(-2)


def multi_rigid(P: np.ndarray, rng: np.random.Generator, thresh_m: float = 0.006, min_frac: float = 0.3,
                min_tracks: int = 8, iters: int = 96, max_models: int = 3) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Sequential trajectory-level RANSAC: the rigid parts of a track set P (T, N, 3).

    Each model (R (T-1, 3, 3), t (T-1, 3), inliers (N,) bool) explains ≥ max(min_tracks,
    min_frac · N) tracks within thresh_m at every frame; the first is the dominant part.
    Drifting clusters smaller than that (occlusion, moving shadows) are left unexplained."""
    N = P.shape[1]
    free = np.ones(N, bool)
    need = max(min_tracks, int(np.ceil(min_frac * N)))
    models = []
    while len(models) < max_models and free.sum() >= need:
        cand = np.nonzero(free)[0]
        idx = np.stack([rng.choice(cand, 3, replace=False) for _ in range(iters)])
        R, t = _traj_fit(P, idx)
        inl = (_traj_residual(P, R, t) < thresh_m) & free
        best = inl[int(np.argmax(inl.sum(1)))]
        if best.sum() < need:
            break
        for _ in range(2):  # refit on the inliers
            R1, t1 = _traj_fit(P, np.nonzero(best)[0])
            best = (_traj_residual(P, R1, t1) < thresh_m) & free
            if best.sum() < 3:
                break
        if best.sum() < need:
            break
        models.append((R1, t1, best))
        free &= ~best
    return models


def apply_models(q0: np.ndarray, P0: np.ndarray, models: list, k: int = 10, force: int | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Move queries q0 (Nq, 3) by the model of the majority of their k nearest inlier tracks
    (P0: tracks at frame 0) → flow (Nq, T, 3), model index (Nq,), distance to the nearest
    explained track (Nq,) (0 with `force`)."""
    Tm1 = models[0][0].shape[0]
    label = np.full(P0.shape[0], -1)
    for m, (_, _, inl) in enumerate(models):
        label[inl] = m
    near = np.zeros(len(q0))
    if force is not None:
        which = np.full(len(q0), force)
    else:
        lab_idx = np.nonzero(label >= 0)[0]
        d = np.linalg.norm(q0[:, None] - P0[lab_idx][None], axis=2)
        nbr = np.argsort(d, axis=1)[:, :min(k, len(lab_idx))]
        votes = label[lab_idx][nbr]
        near = np.take_along_axis(d, nbr[:, :1], 1)[:, 0]
        which = np.array([np.bincount(v, minlength=len(models)).argmax() for v in votes])
    flow = np.repeat(q0[:, None], Tm1 + 1, 1).astype(np.float64)
    for m, (R, t, _) in enumerate(models):
        sel = which == m
        if sel.any():
            flow[sel, 1:] = np.einsum("tij,qj->qti", R, q0[sel]) + t[None]
    return flow, which, near
