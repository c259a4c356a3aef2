"""Door geometry from synthetic points: door plane, hinge line, opening angle, arc keypoints."""
import numpy as np

from bridgeact.geometry.articulation import arc_frames, door_state, estimate_hinge, opening_sign, turned_pose


def _grid(a: np.ndarray, b: np.ndarray, o: np.ndarray, la: float, lb: float, step: float = 0.01) -> np.ndarray:
    s, t = np.meshgrid(np.arange(0, la + 1e-9, step), np.arange(0, lb + 1e-9, step))
    return o + s.reshape(-1, 1) * a + t.reshape(-1, 1) * b


def _cabinet(open_rad: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Carcass front at x = 0.65 (facing the robot, −x), door hinged at y = −0.15 (the robot's right),
    0.3 wide, swung open by open_rad; handle 5.5 cm off the door, 3.5 cm from its free edge."""
    hinge = np.array([0.65, -0.15, 0.0])
    c, s = np.cos(open_rad), np.sin(open_rad)
    along = np.array([-s, c, 0.0])  # hinge → free edge
    out = np.array([-c, -s, 0.0])  # door outward normal
    door = _grid(along, np.array([0.0, 0.0, 1.0]), hinge + [0, 0, 0.01], 0.3, 0.4)
    top = _grid(np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.array([0.65, -0.15, 0.42]), 0.3, 0.3)
    side = _grid(np.array([1.0, 0, 0]), np.array([0, 0, 1.0]), np.array([0.65, -0.15, 0.01]), 0.3, 0.4)
    handle = hinge + along * 0.265 + out * 0.055 + [0, 0, 0.22]
    bar = handle + np.linspace(-0.05, 0.05, 11)[:, None] * [0, 0, 1.0]
    return np.concatenate([door, top, side, bar]), handle, hinge


def test_side_hinge_closed_and_open():
    for deg in (0.0, 50.0):
        pts, handle, hinge = _cabinet(np.radians(deg))
        h = estimate_hinge(pts, handle)
        assert h is not None and h.kind == "side"
        assert np.linalg.norm((h.point - hinge)[:2]) < 0.02
        assert abs(abs(h.axis[2]) - 1) < 1e-3
        _, angle = door_state(pts, handle)
        assert abs(np.degrees(angle) - deg) < 3


def test_bottom_hinge():
    # oven: front at x = 0.6, door 0.4 wide (y), hinged at its bottom z = 0.03, handle near its top
    door = _grid(np.array([0, 1.0, 0]), np.array([0, 0, 1.0]), np.array([0.6, -0.2, 0.03]), 0.4, 0.25)
    handle = np.array([0.545, 0.0, 0.245])
    h = estimate_hinge(np.concatenate([door, handle + np.linspace(-0.08, 0.08, 17)[:, None] * [0, 1.0, 0]]), handle)
    assert h is not None and h.kind == "bottom"
    assert abs(h.point[2] - 0.03) < 0.015 and abs(abs(h.axis[1]) - 1) < 1e-3


def test_arc_keeps_radius_and_opens_outward():
    pts, handle, _ = _cabinet(0.0)
    h = estimate_hinge(pts, handle)
    pos, rot = arc_frames(handle, h, np.radians(40), 11, opening=True)
    r = np.linalg.norm((pos - h.point)[:, :2], axis=1)
    np.testing.assert_allclose(r, r[0], atol=1e-9)
    assert (pos[1] - pos[0]) @ h.normal > 0  # starts out along the door normal (toward the robot)
    np.testing.assert_allclose(rot[-1] @ (handle - h.point) + h.point, pos[-1], atol=1e-9)
    assert opening_sign(handle, h) * (rot[1] @ [1.0, 0, 0] - [1.0, 0, 0]) @ [0, 1.0, 0] > 0  # the turn's sense
    T = np.eye(4)
    T[:3, 3] = handle
    np.testing.assert_allclose(turned_pose(T, h, np.radians(40), True)[:3, 3], pos[-1], atol=1e-9)


def _open_oven(open_rad: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Oven facing the robot (−x): carcass top (z = 0.3) and right side seen, its 0.4 m wide leaf
    hinged at (0.6, ·, 0.03) along y and swung open by open_rad (its top toward the robot, its face
    tilted down), the bar under the leaf not seen. → (points, true bar centre, true leaf normal)."""
    c, s = np.cos(open_rad), np.sin(open_rad)
    up = np.array([-s, 0.0, c])  # along the leaf, hinge → top edge
    n = np.array([-c, 0.0, -s])  # the leaf's outward normal
    hinge = np.array([0.6, -0.2, 0.03])
    leaf = _grid(np.array([0, 1.0, 0]), up, hinge - 0.02 * n, 0.4, 0.26, 0.005)  # its inner face, seen from above
    top = _grid(np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.array([0.62, -0.2, 0.3]), 0.28, 0.4)
    side = _grid(np.array([1.0, 0, 0]), np.array([0, 0, 1.0]), np.array([0.62, -0.2, 0.01]), 0.28, 0.28)
    bar = hinge + np.array([0, 0.2, 0]) + up * (0.26 - 0.035) + n * 0.055
    return np.concatenate([leaf, top, side]), bar, n


def test_tilted_leaf_gives_the_bar_and_the_bottom_hinge():
    from bridgeact.geometry.leaf import leaf_bar, tilted_leaf

    for deg in (25.0, 35.0):
        pts, bar, n = _open_oven(np.radians(deg))
        centre, axis, normal = leaf_bar(pts, np.array([0.2, -0.8, 0.6]), 0.4)
        assert np.linalg.norm(centre - bar) < 0.03 and abs(axis[1]) > 0.99 and normal @ n > 0.99
        h, angle = door_state(pts, bar)
        assert h.kind == "bottom" and abs(h.point[2] - 0.03) < 0.02 and abs(np.degrees(angle) - deg) < 3
    assert tilted_leaf(_cabinet(0.0)[0]) is None  # an upright front is no tilted leaf
