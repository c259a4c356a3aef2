"""`rgbd` grounder: regions from one RGB-D frame and a text prompt — no simulator labels.

Pipeline (classical, weight-free, so it runs offline on any RGB-D camera):
1. back-project the frame to world points; drop the robot's own pixels (the
   self-filter mask the robot computes from its URDF at its measured joints);
2. fit the support plane with RANSAC (open3d) and keep points ≥ 4 mm above it;
3. cluster those points in 3D (open3d DBSCAN);
4. score clusters against the prompt: each point gets a colour class that
   shading does not change (CIELAB hue for chromatic points; light or dark
   for achromatic ones), a cluster's score is the prompt colour's share times
   a size prior for the prompt's object type; where a cluster holds several
   touching objects (another colour class ≥ 15 %), the region grows from the
   prompt-coloured points through everything but the other objects' colours.
The region's `info["candidates"]` lists the chosen cluster (score 1.0) and every other matching
cluster standing more than 3 cm from it, scored relative to the best; `info["accept"]` (0.8) is
the share of the best at which a rival makes the phrase ambiguous (`grounding.verify`).
Handle prompts look for the handle in front of the object (`_handle`); when that fails the region
is the whole object and `recovered=True` (the paper's part → object fallback).
"""
from __future__ import annotations

import cv2
import numpy as np

from bridgeact.grounding.base import Grounder, GroundingError, Observation, Region
from bridgeact.spec import NAMED_COLORS, TYPE_SIZES


def _lab(rgb_u8: np.ndarray) -> np.ndarray:
    """(..., 3) uint8 RGB → (..., 3) float Lab (OpenCV 8-bit scale, a/b centred on 0)."""
    flat = rgb_u8.reshape(-1, 1, 3).astype(np.uint8)
    lab = cv2.cvtColor(flat, cv2.COLOR_RGB2LAB).reshape(rgb_u8.shape).astype(np.float32)
    lab[..., 1:] -= 128.0
    return lab


ACHROMATIC_CHROMA = 14.0  # below this chroma a colour is white/gray/black: shading changes lightness only
DARK_L = 70.0


def colour_class(lab: np.ndarray, hues: np.ndarray) -> np.ndarray:
    """(N, 3) Lab → (N,) class: 0 light achromatic (white/gray), 1 black, 2+k nearest chromatic hue k."""
    chroma = np.hypot(lab[:, 1], lab[:, 2])
    hue = np.arctan2(lab[:, 2], lab[:, 1])
    dh = np.abs((hue[:, None] - hues[None, :] + np.pi) % (2 * np.pi) - np.pi)
    cls = 2 + np.asarray(_GROUP)[np.argmin(dh, axis=1)]
    cls[chroma < ACHROMATIC_CHROMA] = np.where(lab[chroma < ACHROMATIC_CHROMA, 0] > DARK_L, 0, 1)
    return cls


_PAL = {n: _lab((np.array(c) * 255).astype(np.uint8)[None])[0] for n, c in NAMED_COLORS.items()}
CHROMATIC = [n for n, v in _PAL.items() if np.hypot(v[1], v[2]) >= ACHROMATIC_CHROMA]
CHROMATIC_HUES = np.array([np.arctan2(_PAL[n][2], _PAL[n][1]) for n in CHROMATIC])


# Colours whose hues lie within 10° are one class (brown and orange differ in lightness only,
# which shading also changes): class index of each chromatic palette entry.
_GROUP = list(range(len(CHROMATIC)))
for _i in range(len(CHROMATIC)):
    for _j in range(_i):
        if abs((CHROMATIC_HUES[_i] - CHROMATIC_HUES[_j] + np.pi) % (2 * np.pi) - np.pi) < np.radians(10):
            _GROUP[_i] = _GROUP[_j]


def class_of_name(name: str) -> int:
    if name in CHROMATIC:
        return 2 + _GROUP[CHROMATIC.index(name)]
    return 1 if name == "black" else 0


def _prior(type_: str | None) -> tuple[float, float] | None:
    """(height, horizontal half-extent) of a type's default size, metres."""
    if type_ is None:
        return None
    s = TYPE_SIZES[type_]
    h = s.get("height", s.get("z", 2 * s.get("radius", 0.04)))
    r = s.get("radius", 0.5 * max(s.get("x", 0.05), s.get("y", 0.05), s.get("length", 0.0)))
    return float(h), float(r)


SPLIT_SIZE = 1.3  # an object split into clusters is merged while the union is this share of its type's width


def aspect_score(type_: str, h: float, r: float) -> float:
    """How near a cluster's height-to-half-width ratio h / r is to the type's default one: exp(-2 |log|)
    in (0, 1] (1: the same ratio, whatever the size; half or twice the ratio: 0.25)."""
    h0, r0 = _prior(type_)
    return float(np.exp(-2.0 * abs(np.log(max(h, 1e-3) / max(r, 1e-3) / (h0 / r0)))))


def parse_prompt(text: str) -> tuple[str | None, str | None]:
    words = text.lower().replace("_", " ").split()
    color = next((w for w in words if w in NAMED_COLORS), None)
    type_ = next((w for w in words if w in TYPE_SIZES), None)
    return ("gray" if color == "grey" else color), type_


def support_plane(pts: np.ndarray) -> tuple[np.ndarray, float]:
    """The dominant plane of world points (N, 3) by open3d RANSAC: unit normal n (z up), offset d0
    (n · p + d0 = 0). Same points → same plane, bit for bit."""
    import open3d as o3d

    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts.astype(np.float64)))
    o3d.utility.random.seed(0)  # open3d's RANSAC / down-sampling draw from a time-seeded RNG otherwise
    sub = pc.random_down_sample(min(1.0, 6000 / len(pts)))
    # probability=1: run all iterations. Below 1 the parallel RANSAC stops early at a
    # thread-timing-dependent hypothesis and the plane (hence the region) varies run to run.
    plane, _ = sub.segment_plane(distance_threshold=0.004, ransac_n=3, num_iterations=150, probability=1.0)
    n, d0 = np.asarray(plane[:3]), float(plane[3])
    return (-n, -d0) if n[2] < 0 else (n, d0)


class RGBDGrounder(Grounder):
    name = "rgbd"

    def __init__(self, min_points: int = 15, eps_m: float = 0.012, above_m: float = 0.004,
                 ambiguous_ratio: float = 0.8) -> None:
        if not 0 < eps_m < 0.1:
            raise ValueError(f"`eps_m` must be in (0, 0.1), got {eps_m}")
        if not 0 < ambiguous_ratio <= 1:
            raise ValueError(f"`ambiguous_ratio` must be in (0, 1], got {ambiguous_ratio}")
        self.min_points, self.eps, self.above = min_points, eps_m, above_m
        self.ambiguous_ratio = ambiguous_ratio  # a rival scoring this share of the best makes it ambiguous
        import open3d  # noqa: F401  (load it now, not in the middle of a tick)

    def ground(self, obs: Observation, object_id: str, text: str, part: str | None = None) -> Region:
        import open3d as o3d

        H, W = obs.depth.shape
        valid = np.isfinite(obs.depth) & (obs.depth > 0)
        if obs.self_mask is not None:
            valid &= ~obs.self_mask
        pts, rgb = obs.points(valid)  # (N, 3) world, (N, 3) in [0, 1]
        pix = np.flatnonzero(valid.ravel())  # pixel index of each point
        if len(pts) < 100:
            raise GroundingError("the depth image is (nearly) empty")
        n, d0 = support_plane(pts)
        height = pts @ n + d0  # (N,) signed distance above the support plane
        keep = height > self.above
        pts, rgb, pix, height = pts[keep], rgb[keep], pix[keep], height[keep]
        if len(pts) < self.min_points:
            raise GroundingError(f"nothing stands on the table where `{text}` should be")
        labels = np.asarray(o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts.astype(np.float64)))
                            .cluster_dbscan(eps=self.eps, min_points=8))
        color, type_ = parse_prompt(text)
        cls = colour_class(_lab((rgb * 255).astype(np.uint8)), CHROMATIC_HUES)  # (N,)
        want = class_of_name(color) if color else None
        prior = _prior(type_)
        best, best_score, best_sel = None, 0.0, None
        scored: list[tuple[float, int, np.ndarray]] = []  # (score, cluster, selection) of every match
        for c in range(labels.max() + 1):
            sel = labels == c
            if sel.sum() < self.min_points:
                continue
            frac = 1.0
            if want is not None:
                match = sel & (cls == want)
                if match.sum() < self.min_points:
                    continue
                share = np.bincount(cls[sel], minlength=2 + len(CHROMATIC)) / sel.sum()
                # dark achromatic points are shadowed surfaces of any object, not another object
                others = [k for k in np.flatnonzero(share >= 0.15) if k != want and (k != 1 or want == 1)]
                frac = float(share[want]) / max(float(share[want]) + sum(share[k] for k in others), 1e-6)
                if others:  # several touching objects: drop the other objects' colours
                    sel = self._grow(pts, match, sel & ~np.isin(cls, others))
            score = frac * np.log1p(sel.sum())
            if prior is not None:
                h = float(height[sel].max())
                r = 0.5 * float(np.max(np.ptp(pts[sel][:, :2], axis=0)))
                score *= np.exp(-abs(np.log(max(h, 1e-3) / prior[0]))) * np.exp(-abs(np.log(max(r, 1e-3) / prior[1])))
            scored.append((float(score), c, sel))
            if score > best_score:
                best, best_score, best_sel = c, score, sel
        if best is None:
            raise GroundingError(f"`{text}` is not visible in the camera frame")
        if want is not None:  # one object seen as several clusters (rim vs. wall): merge same-colour neighbours
            best_sel = self._merge(pts, labels, cls, want, best, best_sel, prior)
        candidates = self._candidates(pts, best_sel, best_score, scored, height, type_)
        recovered = part is not None
        if part is not None and "handle" in part:
            # a handle bar on thin posts may be its own cluster (and another colour): attach small
            # clusters standing within 3 cm of the object before looking for it
            from scipy.spatial import cKDTree

            tree = cKDTree(pts[best_sel])
            c_obj = pts[best_sel].mean(axis=0)
            toward = -c_obj[:2] / max(float(np.linalg.norm(c_obj[:2])), 1e-6)  # toward the robot base
            front = float(np.max((pts[best_sel][:, :2] - c_obj[:2]) @ toward))
            for c in range(labels.max() + 1):
                other = (labels == c) & ~best_sel
                if 0 < other.sum() < 0.15 * best_sel.sum():
                    d, _ = tree.query(pts[other], k=1, distance_upper_bound=0.08)
                    ahead = float(np.median((pts[other][:, :2] - c_obj[:2]) @ toward)) - front
                    # bars stand up to ~7 cm off the front on posts the camera may not resolve
                    if np.isfinite(d).any() and (d.min() < 0.03 or -0.01 < ahead < 0.08):
                        best_sel = best_sel | other
            found = self._handle(pts, best_sel)
            if found is not None:
                (best_sel, facing), recovered = found, False
        mask = np.zeros(H * W, bool)
        mask[pix[best_sel]] = True
        return Region(object_id, None if recovered else part, pts[best_sel], rgb[best_sel], mask.reshape(H, W),
                      score=float(best_score), recovered=recovered,
                      info={"prompt_color": color, "prompt_type": type_, "cluster": int(best),
                            "candidates": candidates, "accept": self.ambiguous_ratio,
                            **({"facing": facing} if part is not None and not recovered else {})})

    def _candidates(self, pts: np.ndarray, best_sel: np.ndarray, best_score: float,
                    scored: list[tuple[float, int, np.ndarray]], height: np.ndarray,
                    type_: str | None) -> list[dict]:
        """The chosen cluster and every other matching cluster standing apart from it (> 3 cm), with
        scores relative to the best (1.0), best first — the verifier's view of rival objects. With a type,
        each rival carries a `type_score`: how near its height-to-width ratio is to the type's (1: the
        same; a bowl's squat ratio as a cup scores ~0.1), so a squat bowl is no rival to "the cup"."""
        from scipy.spatial import cKDTree

        tree = cKDTree(pts[best_sel])
        out = [{"score": 1.0, "points": int(best_sel.sum()),
                "centroid": [round(float(x), 4) for x in pts[best_sel].mean(0)]}]
        for score, _, sel in sorted(scored, key=lambda t: -t[0]):
            if (sel & best_sel).any():
                continue
            d, _ = tree.query(pts[sel], k=1, distance_upper_bound=0.03)
            if np.isfinite(d).any():
                continue
            cand = {"score": round(score / best_score, 4), "points": int(sel.sum()),
                    "centroid": [round(float(x), 4) for x in pts[sel].mean(0)]}
            if type_ is not None:
                cand["type_score"] = round(aspect_score(type_, float(height[sel].max()),
                                                        0.5 * float(np.max(np.ptp(pts[sel][:, :2], axis=0)))), 4)
            out.append(cand)
        return out[:4]

    def _handle(self, pts: np.ndarray, sel: np.ndarray, bin_m: float = 0.005,
                max_depth_m: float = 0.12) -> tuple[np.ndarray, np.ndarray] | None:
        """A handle is the sparse structure standing off the object's front (the side facing the robot,
        or up to 80° from it: a door swung open). → (handle mask, front normal u (3,)) or None.

        Walk from the point sticking out furthest toward the robot back into the object in
        `bin_m` slabs; the object's bulk begins at the first slab holding ≥ 3× the mean count
        of the slabs in front of it (bar and posts are thin; door and side faces are not).
        """
        obj = pts[sel]
        c = obj.mean(axis=0)
        nb = int(max_depth_m / bin_m)
        base = np.arctan2(-c[1], -c[0])  # horizontal direction toward the robot base
        best = None
        for da in np.radians(np.arange(-80.0, 80.1, 2.5)):  # the front face's normal: where it is sharpest
            u_ = np.array([np.cos(base + da), np.sin(base + da), 0.0])
            s_ = (obj - c) @ u_  # (N,) how far toward the robot
            top_ = float(s_.max())
            counts_ = np.histogram(s_, bins=nb, range=(top_ - nb * bin_m, top_))[0][::-1]  # front → back
            sharp = float(counts_.max()) / max(float(counts_.sum()), 1.0)
            if best is None or sharp > best[0]:
                best = (sharp, u_, s_, top_, counts_)
        _, u, s, top, counts = best
        cut = None
        for k in range(2, nb):
            if counts[k] >= max(3.0 * counts[:k].mean(), 25):
                cut = top - k * bin_m
                break
        if cut is None:
            return None
        out = s > cut + 0.5 * bin_m
        if out.sum() < self.min_points // 2 or out.sum() > 0.4 * len(s):
            return None
        handle = np.zeros_like(sel)
        handle[np.flatnonzero(sel)[out]] = True
        return handle, u  # the mask and the front's outward normal (3,), the way the handle faces

    def _merge(self, pts: np.ndarray, labels: np.ndarray, cls: np.ndarray, want: int, best: int,
               sel: np.ndarray, prior: tuple[float, float] | None, gap_m: float = 0.02) -> np.ndarray:
        """The best cluster with the same-colour clusters of the same object: within `gap_m` of it (rim vs.
        wall), or — with a type — any whose union with it spans no more than a generously sized one of
        that type (a bowl's or basket's near and far walls, the floor between them hidden)."""
        from scipy.spatial import cKDTree

        wide = 2 * SPLIT_SIZE * prior[1] + 0.02 if prior is not None else 0.0  # m, the union's widest span
        gap = max(gap_m, wide)
        tree = cKDTree(pts[sel])
        for c in range(labels.max() + 1):
            other = labels == c
            if c == best or other.sum() < self.min_points or np.mean(cls[other] == want) < 0.5:
                continue
            d, _ = tree.query(pts[other], k=1, distance_upper_bound=gap)
            if not np.isfinite(d).any():
                continue
            union = sel | (other & (cls == want))
            if float(d.min()) <= gap_m or float(np.max(np.ptp(pts[union][:, :2], axis=0))) <= wide:
                sel = union
        return sel

    def _grow(self, pts: np.ndarray, seed: np.ndarray, within: np.ndarray, rounds: int = 3) -> np.ndarray:
        """Region growing from `seed` through `within` points, `rounds` dilations of eps/2."""
        from scipy.spatial import cKDTree

        sel = seed & within
        tree = cKDTree(pts)
        for _ in range(rounds):
            nb = tree.query_ball_point(pts[sel], r=self.eps / 2)
            grown = np.zeros(len(pts), bool)
            grown[np.unique(np.concatenate([np.asarray(x, int) for x in nb]))] = True
            grown &= within
            if grown.sum() == sel.sum():
                break
            sel = grown | sel
        return sel
