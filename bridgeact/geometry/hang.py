"""hang_on geometry from grounded points only: a mug's handle ring and a hook's peg.

- `mug_handle`: the rim circle (fitted to the top slab) gives the mug's axis; the
  handle is what stands outside the rim below it. The grounder's region often
  leaves the thin handle out (its own cluster), so camera points in a shell just
  outside the rim are added; where none are seen (the handle faces away from the
  camera) the handle is taken to point away from the camera.
- `peg_geometry`: the hook is a post with a horizontal peg; points above the peg
  band are the post alone (its axis); the peg is what stands off the post in the
  band, its direction from the post to the tip, its tip stopper the highest points
  at the tip.
- `hang_keypoints`: the next leg of the hang (hole-centre goals and the turn),
  chosen from where the ring's hole is relative to the peg.

Assumption (documented, not per scenario): the handle's outer bar takes a quarter
of the handle's radial reach, and the ring is centred on the mug's mid height.
Frames: world, metres.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bridgeact.geometry.shapes import fit_circle


@dataclass
class MugHandle:
    centre: np.ndarray  # (2,) mug axis xy
    r_rim: float  # fitted rim radius (middle of the rim's top face)
    r_wall: float  # outer wall radius
    top: float  # rim top z
    bottom: float  # bottom z
    direction: np.ndarray  # (3,) horizontal unit vector from the axis toward the handle
    hole: np.ndarray  # (3,) centre of the handle ring's hole
    hole_half: np.ndarray  # (2,) half extents of the hole: radial, vertical
    seen: int  # handle points seen (0: direction guessed from the camera)


def _rim(pts: np.ndarray) -> tuple[np.ndarray, float, float, np.ndarray]:
    """→ (centre xy, fitted rim radius, top z, top-slab points)."""
    top = float(np.percentile(pts[:, 2], 97))
    slab = pts[pts[:, 2] > top - 0.008]
    c, r = fit_circle(slab[:, :2] if len(slab) >= 5 else pts[:, :2])
    return c, r, top, slab


def handle_shell(mug: np.ndarray, cloud: np.ndarray) -> np.ndarray:
    """Points of `cloud` (M, 3) in the shell where a handle stands: 6 mm–5 cm outside the rim
    fitted to `mug` (N, 3), between 8 mm above its bottom and 1 cm below its rim."""
    c, r, top, _ = _rim(mug)
    bottom = float(mug[:, 2].min())
    rr = np.linalg.norm(cloud[:, :2] - c, axis=1)
    sel = (rr > r + 0.006) & (rr < r + 0.05) & (cloud[:, 2] > bottom + 0.008) & (cloud[:, 2] < top - 0.01)
    return cloud[sel]


def mug_handle(mug: np.ndarray, cam_pos: np.ndarray | None = None) -> MugHandle:
    """An upright mug's points (N, 3), its handle's included where seen → its handle ring.

    The handle's direction is the reach-weighted mean bearing of the points standing outside
    the rim, within ±40° of their densest bearing (a neighbour's stray points do not pull it).
    """
    c, r, top, slab = _rim(mug)
    bottom = float(mug[:, 2].min())
    rs = np.linalg.norm(slab[:, :2] - c, axis=1)
    r_wall = float(np.percentile(rs, 95)) if len(rs) >= 5 else r
    out = handle_shell(mug, mug)
    v = out[:, :2] - c
    reach = np.linalg.norm(v, axis=1) - r
    if len(out):
        bearings = np.arctan2(v[:, 1], v[:, 0])
        near = np.abs(np.angle(np.exp(1j * (bearings[:, None] - bearings[None, :])))) < np.radians(40)
        keep = near[int(np.argmax(near.sum(1)))]
        d = (v[keep] * reach[keep, None]).sum(0)
        r_out = float(np.max(np.linalg.norm(v[keep], axis=1)))
        h_top = float(np.max(out[keep, 2]))
    else:  # unseen: behind the mug as the camera looks
        d = c - (np.asarray(cam_pos, float)[:2] if cam_pos is not None else np.zeros(2))
        r_out, h_top = r_wall + 0.8 * r, bottom + 0.8 * (top - bottom)
    d = d / max(float(np.linalg.norm(d)), 1e-9)
    mid = (top + bottom) / 2
    bar = (r_out - r_wall) / 4  # the outer bar's thickness (see the module note)
    rho = r_wall + (r_out - r_wall - bar) / 2
    hole = np.array([c[0] + d[0] * rho, c[1] + d[1] * rho, mid])
    half = np.array([(r_out - r_wall - bar) / 2, max(h_top - mid - bar, 0.005)])
    return MugHandle(c, r, r_wall, top, bottom, np.array([d[0], d[1], 0.0]), hole, half,
                     int(len(out) and keep.sum()))


@dataclass
class Peg:
    root: np.ndarray  # (3,) where the peg leaves the post, on its axis
    tip: np.ndarray  # (3,) the peg's free end, on its axis
    direction: np.ndarray  # (3,) horizontal unit vector from the post toward the tip
    half: float  # half thickness (vertical)
    stopper_top: float  # top z of the stopper at the tip


def peg_geometry(hook: np.ndarray) -> Peg:
    """A hook's points (N, 3): an upright post with a horizontal peg standing off it → the peg."""
    zmax = float(np.percentile(hook[:, 2], 99.5))
    # the peg band: points standing off the post's top part; the post alone above the band
    upper = hook[hook[:, 2] > zmax - 0.15]
    cp = upper[upper[:, 2] > zmax - 0.01]
    lo, hi = cp[:, :2].min(0), cp[:, :2].max(0)
    post_c, post_half = (lo + hi) / 2, float(np.max(hi - lo)) / 2
    rr = np.linalg.norm(upper[:, :2] - post_c, axis=1)
    off = upper[rr > post_half + 0.01]
    if len(off) < 5:
        raise ValueError("no peg stands off the hook's post")
    e2 = (off[:, :2] - post_c).mean(0)
    e2 /= max(float(np.linalg.norm(e2)), 1e-9)
    s = (off[:, :2] - post_c) @ e2
    lat = (off[:, :2] - post_c) @ np.array([-e2[1], e2[0]])
    s_tip = float(np.percentile(s, 99))
    shaft = off[s < s_tip - 0.015]  # the peg without its tip stopper
    if len(shaft) < 3:
        shaft = off
    z_lo, z_hi = float(np.percentile(shaft[:, 2], 5)), float(np.percentile(shaft[:, 2], 95))
    zc, half = (z_lo + z_hi) / 2, max((z_hi - z_lo) / 2, 0.003)
    lc = (float(np.percentile(lat, 5)) + float(np.percentile(lat, 95))) / 2
    base = post_c + np.array([-e2[1], e2[0]]) * lc
    stopper = off[s > s_tip - 0.012]
    e = np.array([e2[0], e2[1], 0.0])
    return Peg(np.array([*(base + e2 * post_half), zc]), np.array([*(base + e2 * s_tip), zc]), e, half,
               max(float(np.percentile(stopper[:, 2], 95)), zc + half))


VIEW_KEY = "hang_on view"  # ctx.memory key part: the hook as seen when the hang's grasp was planned


def hook_points(memory: dict, hook_id: str, pts: np.ndarray) -> np.ndarray:
    """The hook's grounded points (N, 3) now, with those seen when the grasp was planned (the arm
    then at home, not between the camera and the peg): a fixed hook, so the views add up."""
    seen = memory.get((hook_id, VIEW_KEY))
    return pts if seen is None else np.concatenate([pts, seen[0].points]).astype(np.float32)


def turn_to_peg(handle_dir: np.ndarray, peg_dir: np.ndarray) -> float:
    """The smaller yaw (rad) turning the handle's direction across the peg (the ring's hole axis along it)."""
    across = np.cross([0.0, 0.0, 1.0], peg_dir)
    a0 = float(np.arctan2(handle_dir[1], handle_dir[0]))
    turns = [float(np.arctan2(w[1], w[0])) - a0 for w in (across, -across)]
    return min(((t + np.pi) % (2 * np.pi) - np.pi for t in turns), key=abs)


def along_peg(hole: np.ndarray, P: Peg) -> tuple[float, float]:
    """A point (3,) against the peg: (how far beyond the tip along it, > 0 past the tip; how far off its
    axis horizontally), metres."""
    rel = hole - P.tip
    s = float(rel @ P.direction)
    return s, float(np.linalg.norm(rel[:2] - s * P.direction[:2]))


# the hole's centre at least this far in from the seen tip: the ring's bar (1 cm wide) then lands on the peg at the
# 1 cm stopper's inner face (the seen tip sits a few mm inside the true one), so the mug drops onto the peg and hangs
STOPPER_CLEAR_M = 0.009
THREAD_TURN_DEG = 35.0  # the ring's hole axis at most this far from the peg's


def threaded(H: MugHandle, P: Peg) -> str | None:
    """None when the peg runs through the handle ring, past the tip's stopper and short of the post —
    let go there, the mug drops onto the peg and hangs — else what is missing."""
    L = float(np.linalg.norm(P.tip - P.root))
    s, lat = along_peg(H.hole, P)
    dz = float(H.hole[2] - P.root[2])
    turn = abs(np.degrees(turn_to_peg(H.direction, P.direction)))
    if not -L + H.r_wall < s < -STOPPER_CLEAR_M:
        return f"ring {s * 100:+.1f} cm from the tip along the peg, need {-L * 100 + H.r_wall * 100:.1f} to {-STOPPER_CLEAR_M * 100:.1f}"
    if lat > H.hole_half[0] - P.half or abs(dz) > H.hole_half[1] - P.half:
        return f"peg outside the ring ({lat * 100:.1f} cm beside, {dz * 100:+.1f} cm above its axis)"
    if turn > THREAD_TURN_DEG:
        return f"ring turned {turn:.0f}° from the peg"
    return None


def threading_height(P: Peg) -> float:
    """Hole-centre height for threading: midway between the peg's bottom and the stopper's top."""
    return (P.root[2] - P.half + P.stopper_top) / 2


def rest_point(H: MugHandle, P: Peg) -> np.ndarray:
    """Where the hole's centre ends: on the peg short of the post, the ring's top bar on the peg."""
    L = float(np.linalg.norm(P.tip - P.root))
    s_on = min(0.4 * L, max(L - H.r_wall - 0.01, 0.01))  # the mug body clear of the post
    on = P.tip - P.direction * s_on
    return np.array([on[0], on[1], P.root[2] + P.half - H.hole_half[1] - 0.003])


def hang_keypoints(H: MugHandle, P: Peg) -> list[tuple[np.ndarray, float]]:
    """The next leg of the hang: three (hole-centre goal (3,) world, yaw turned by then (rad)).

    Leg chosen from where the hole is: far → lift (half turned) above the stopper, over the point
    4 cm beyond the tip, down to threading height; in front of the tip at threading height or
    already over the peg → slide along the peg past the stopper, then lower onto it.
    """
    yaw = turn_to_peg(H.direction, P.direction)
    z_in = threading_height(P)
    rest = rest_point(H, P)
    h = H.hole
    s, lat = along_peg(h, P)
    lined_up = lat < 0.5 * H.hole_half[0] and abs(h[2] - z_in) < 0.5 * (H.hole_half[1] - P.half)
    L = float(np.linalg.norm(P.tip - P.root))
    if lined_up and -L < s < 0.08:
        on = np.array([rest[0], rest[1], z_in])
        return [((h + on) / 2, yaw), (on, yaw), (rest, yaw)]
    beyond = P.tip + P.direction * 0.04
    z_hi = max(z_in + 0.05, P.stopper_top + (h[2] - H.bottom) + 0.02)  # the mug's bottom over the stopper
    return [(np.array([h[0], h[1], z_hi]), yaw / 2), (np.array([beyond[0], beyond[1], z_hi]), yaw),
            (np.array([beyond[0], beyond[1], z_in]), yaw)]
