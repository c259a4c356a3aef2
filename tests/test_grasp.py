"""Grasp sampling on synthetic clouds: top-down on a cylinder, front grasps on handle bars."""
import numpy as np

from bridgeact.skills.grasp import GraspConfig, sample_grasps, sample_handle_grasps, sample_rim_grasps


def _cylinder(c=(0.5, -0.1), r=0.03, h=0.09, n=600, seed=0):
    rng = np.random.default_rng(seed)
    a, z = rng.uniform(-np.pi / 2, np.pi / 2, n), rng.uniform(0, h, n)  # the half facing +x (camera)
    side = np.stack([c[0] + r * np.cos(a), c[1] + r * np.sin(a), z], axis=1)
    b = rng.uniform(0, 2 * np.pi, 200)
    rim = np.stack([c[0] + r * np.cos(b), c[1] + r * np.sin(b), np.full(200, h)], axis=1)
    return np.concatenate([side, rim])


def test_top_down_grasp_centres_on_the_cylinder_axis():
    pts = _cylinder()
    cands = sample_grasps(pts, np.zeros((0, 3)), lambda T: True, GraspConfig())
    assert cands
    best = cands[0]
    assert np.linalg.norm(best.T_world_ee[:2, 3] - [0.5, -0.1]) < 0.005
    assert abs(best.width_m - 0.06) < 0.008
    assert best.T_world_ee[2, 2] < -0.99  # approach straight down
    assert np.allclose(best.pregrasp()[:3, 3], best.T_world_ee[:3, 3] + [0, 0, 0.12])


def test_too_wide_objects_have_no_top_down_grasp():
    assert sample_grasps(_cylinder(r=0.05), np.zeros((0, 3)), lambda T: True) == []


def test_obstacle_in_the_finger_sweep_rejects_the_grasp():
    pts = _cylinder()
    wall = np.stack([np.full(50, 0.5), np.linspace(-0.2, 0.0, 50), np.full(50, 0.05)], axis=1)
    wall = np.concatenate([wall + [dx, 0, 0] for dx in np.linspace(-0.05, 0.05, 11)])
    assert sample_grasps(pts, wall, lambda T: True) == []


def test_handle_grasp_straddles_a_horizontal_bar_from_above_and_a_vertical_one_from_the_front():
    y = np.linspace(-0.06, 0.06, 80)
    bar = np.stack([np.full_like(y, 0.5), y, np.full_like(y, 0.15)], axis=1)  # horizontal, along y
    posts = np.array([[0.52, -0.05, 0.15], [0.52, 0.05, 0.15], [0.54, -0.05, 0.15], [0.54, 0.05, 0.15]])
    cands = sample_handle_grasps(np.concatenate([bar, posts]), lambda T: True)
    assert cands
    T = cands[0].T_world_ee
    assert np.allclose(T[:3, 2], [0, 0, -1], atol=1e-6)  # from above
    assert abs(T[0, 1]) > 0.99  # fingers close front-back across the bar (along the pull)
    assert np.linalg.norm(T[:2, 3] - [0.5, 0.0]) < 0.01
    assert cands[0].open_m < 0.08  # the back finger must fit between the bar and the front
    assert cands[0].pregrasp(0.1)[2, 3] == T[2, 3] + 0.1  # backed off upward
    front = [c for c in cands if c.approach is not None and c.approach[0] > 0.99]
    assert front and abs(front[0].T_world_ee[2, 1]) > 0.99  # the level front grasp is still offered
    z = np.linspace(0.1, 0.25, 80)
    upright = np.stack([np.full_like(z, 0.5), np.full_like(z, 0.1), z], axis=1)
    c = sample_handle_grasps(upright, lambda T: True)[0]
    radial = np.array([0.5, 0.1, 0.0]) / np.hypot(0.5, 0.1)
    assert np.allclose(c.T_world_ee[:3, 2], radial, atol=1e-6)  # vertical bar: level, away from the robot
    assert abs(c.T_world_ee[2, 1]) < 1e-6 and abs(c.T_world_ee[:3, 1] @ radial) < 1e-6  # closes horizontally across


def test_only_reachable_motion_raises_the_score():
    y = np.linspace(-0.06, 0.06, 80)
    bar = np.stack([np.full_like(y, 0.5), y, np.full_like(y, 0.15)], axis=1)
    stuck = sample_handle_grasps(bar, lambda T: T[0, 3] >= 0.499)  # nothing reachable nearer the robot
    free = sample_handle_grasps(bar, lambda T: True)
    assert stuck and free and stuck[0].score < free[0].score


def test_rim_grasp_pinches_the_wall_of_a_wide_mug_away_from_its_handle():
    th = np.linspace(-np.pi, np.pi, 200, endpoint=False)
    rim = np.stack([0.5 + 0.04 * np.cos(th), 0.04 * np.sin(th), np.full_like(th, 0.09)], axis=1)
    wall = np.concatenate([rim - [0, 0, dz] for dz in np.linspace(0, 0.08, 9)])
    floor = np.stack([0.5 + 0.02 * np.cos(th), 0.02 * np.sin(th), np.full_like(th, 0.005)], axis=1)
    handle = np.stack([np.full(20, 0.5), np.linspace(0.045, 0.075, 20), np.full(20, 0.05)], axis=1)  # +y side
    pts = np.concatenate([wall, floor, handle])
    assert sample_grasps(pts, np.zeros((0, 3)), lambda T: True) == []  # 8 cm: too wide to span
    cands = sample_rim_grasps(pts, np.zeros((0, 3)), lambda T: True)
    assert cands
    for c in cands:
        p = c.T_world_ee[:3, 3]
        r = np.hypot(p[0] - 0.5, p[1])
        assert abs(r - 0.037) < 0.004  # on the wall
        ang = np.arctan2(p[1], p[0] - 0.5)
        assert abs(np.angle(np.exp(1j * (ang - np.pi / 2)))) >= np.radians(39)  # not at the handle (+y)
        radial = np.array([p[0] - 0.5, p[1], 0]) / r
        assert abs(c.T_world_ee[:3, 1] @ radial) > 0.99  # closes across the wall
    lid = np.concatenate([np.stack([0.5 + r * np.cos(th), r * np.sin(th), np.full_like(th, 0.09)], 1)
                          for r in np.linspace(0.0, 0.04, 6)])
    solid = np.concatenate([wall, lid])
    assert sample_rim_grasps(solid, np.zeros((0, 3)), lambda T: True) == []  # a closed top has no rim


def _synthetic_mug(handle_deg: float, seen: bool = True) -> np.ndarray:
    """A mug (radius 4 cm, 9 cm tall) at (0.5, 0) with a 3.5 cm handle ring toward handle_deg."""
    th = np.linspace(-np.pi, np.pi, 120, endpoint=False)
    wall = np.concatenate([np.stack([0.5 + r * np.cos(th), r * np.sin(th), np.full_like(th, z)], 1)
                           for r in (0.035, 0.04) for z in np.linspace(0.01, 0.09, 9)])
    if not seen:
        return wall
    a = np.radians(handle_deg)
    u = np.array([np.cos(a), np.sin(a), 0.0])
    rr = np.linspace(0.042, 0.073, 12)
    bars = [np.array([0.5, 0, 0]) + np.outer(rr, u) + [0, 0, z] for z in (0.074, 0.016)]
    outer = np.array([0.5, 0, 0]) + 0.071 * u + np.outer(np.linspace(0.016, 0.074, 12), [0, 0, 1.0])
    return np.concatenate([wall, *bars, outer])


def test_mug_handle_finds_the_ring_from_points_outside_the_rim():
    from bridgeact.geometry.hang import mug_handle

    for deg in (60.0, 115.0, -30.0):
        H = mug_handle(_synthetic_mug(deg))
        a = np.radians(deg)
        assert np.degrees(np.arccos(H.direction @ [np.cos(a), np.sin(a), 0.0])) < 3.0
        hole_true = np.array([0.5 + 0.0535 * np.cos(a), 0.0535 * np.sin(a), 0.045])
        assert np.linalg.norm(H.hole - hole_true) < 0.006
        assert H.seen > 0 and 0.008 < H.hole_half[0] < 0.016
    unseen = mug_handle(_synthetic_mug(0.0, seen=False), cam_pos=np.array([0.2, -0.8, 0.6]))
    assert unseen.seen == 0 and unseen.direction @ np.array([0.3, 0.8, 0.0]) > 0  # away from the camera


def _synthetic_hook(yaw_deg: float) -> np.ndarray:
    """A 30 cm post at (0.68, 0.12) with a 10 cm peg at 25 cm toward yaw_deg (12 mm thick, 16 mm stopper)."""
    rng = np.random.default_rng(0)
    post = np.c_[rng.uniform(-0.0125, 0.0125, (600, 2)) + [0.68, 0.12], rng.uniform(0.01, 0.3, 600)]
    a = np.radians(yaw_deg)
    e, n = np.array([np.cos(a), np.sin(a)]), np.array([-np.sin(a), np.cos(a)])
    s = rng.uniform(0.0125, 0.1125, 300)
    peg = np.c_[[0.68, 0.12] + np.outer(s, e) + np.outer(rng.uniform(-0.006, 0.006, 300), n),
                rng.uniform(0.244, 0.256, 300)]
    s2 = rng.uniform(0.1025, 0.1125, 40)
    stop = np.c_[[0.68, 0.12] + np.outer(s2, e), rng.uniform(0.256, 0.266, 40)]
    return np.concatenate([post, peg, stop])


def test_peg_geometry_gives_the_peg_axis_tip_and_stopper():
    from bridgeact.geometry.hang import peg_geometry

    for yaw in (180.0, 150.0):
        P = peg_geometry(_synthetic_hook(yaw))
        a = np.radians(yaw)
        assert P.direction @ [np.cos(a), np.sin(a), 0.0] > 0.995
        tip = np.array([0.68 + 0.1125 * np.cos(a), 0.12 + 0.1125 * np.sin(a), 0.25])
        assert np.linalg.norm(P.tip - tip) < 0.006
        assert abs(P.half - 0.006) < 0.002 and abs(P.stopper_top - 0.266) < 0.003


def test_hang_keypoints_thread_the_ring_along_the_peg():
    from dataclasses import replace

    from bridgeact.geometry.hang import hang_keypoints, mug_handle, peg_geometry, threading_height

    H, P = mug_handle(_synthetic_mug(115.0)), peg_geometry(_synthetic_hook(180.0))
    legs = hang_keypoints(H, P)  # far from the peg: lift, over the point beyond the tip, down
    (g1, y1), (g2, y2), (g3, y3) = legs
    assert g1[2] > P.stopper_top + (H.hole[2] - H.bottom) and abs(y2 - np.radians(-25.0)) < np.radians(3)
    assert abs(g3[2] - threading_height(P)) < 1e-9 and (g3 - P.tip) @ P.direction > 0.03
    H2 = replace(H, hole=g3, direction=np.array([0.0, 1.0, 0.0]))
    (m, _), (on, _), (rest, yaw) = hang_keypoints(H2, P)  # lined up: slide over the peg, lower onto it
    assert (on - P.tip) @ P.direction < -0.02 and rest[2] < on[2] and abs(yaw) < 0.01


def test_threaded_is_the_peg_through_the_ring_past_the_stopper():
    from dataclasses import replace

    from bridgeact.geometry.hang import THREAD_TURN_DEG, mug_handle, peg_geometry, threaded

    H, P = mug_handle(_synthetic_mug(90.0)), peg_geometry(_synthetic_hook(180.0))  # handle +y: hole axis along x
    on_peg = P.tip - P.direction * 0.04
    assert threaded(replace(H, hole=on_peg), P) is None
    assert "from the tip" in threaded(replace(H, hole=P.tip + P.direction * 0.03), P)  # beyond the tip
    assert "from the tip" in threaded(replace(H, hole=P.tip - P.direction * 0.005), P)  # at the stopper
    assert "outside the ring" in threaded(replace(H, hole=on_peg + [0, 0.03, 0]), P)  # beside the peg
    assert "outside the ring" in threaded(replace(H, hole=on_peg + [0, 0, 0.03]), P)  # above it
    a = np.radians(90.0 + THREAD_TURN_DEG + 10)
    assert "turned" in threaded(replace(H, hole=on_peg, direction=np.array([np.cos(a), np.sin(a), 0.0])), P)


def test_ring_along_peg_turns_the_held_mug_about_its_hole_to_lay_the_ring_along_the_peg():
    from bridgeact.skills.ops.hang_on import RingAlongPeg
    from bridgeact.geometry.hang import mug_handle, peg_geometry, turn_to_peg
    from bridgeact.skills.poses import frame

    mug, hook = _synthetic_mug(115.0), _synthetic_hook(180.0)  # the ring needs −25° (test above)
    T0 = frame([0.5, 0.0, 0.09], [0, 0, -1.0], [1.0, 0, 0])  # top-down at the rim, T_world_ee
    model = (T0[:3, :3].T @ (mug - T0[:3, 3]).T).T  # the mug in the TCP frame (the grasp-time model)

    def at(T: np.ndarray) -> np.ndarray:
        return (T[:3, :3] @ model.T).T + T[:3, 3]

    W = [T0.copy() for _ in range(3)]
    for k, V in enumerate(W):
        V[:3, 3] += [0.03 * (k + 1), 0.02 * (k + 1), 0.05 * (k + 1)]  # the flow's carry, no turn
    out = RingAlongPeg(at, lambda: hook)(W, T0)
    P = peg_geometry(hook)
    H0 = mug_handle(mug)
    for k, (V, Wk) in enumerate(zip(out, W)):
        hole_flow = Wk[:3, :3] @ T0[:3, :3].T @ (H0.hole - T0[:3, 3]) + Wk[:3, 3]
        Hk = mug_handle(at(V))
        assert np.linalg.norm(Hk.hole - hole_flow) < 0.004  # the ring where the flow put it
        left = np.degrees(turn_to_peg(Hk.direction, P.direction))
        assert abs(left - (-25.0) * (1 - (k + 1) / 3)) < 3.0  # ramped: aligned at the horizon's end
    capped = RingAlongPeg(at, lambda: hook, max_turn_rad=np.radians(10))(W, T0)[-1]
    assert abs(np.degrees(turn_to_peg(mug_handle(at(capped)).direction, P.direction)) + 15.0) < 3.0
    assert RingAlongPeg(at, lambda: None)(W, T0) == W  # no hook seen: the flow's waypoints


def test_out_of_a_straight_down_reach_the_approach_tilts_toward_the_base():
    pts = _cylinder(c=(0.22, 0.22))
    down = lambda T: T[2, 2] < -0.99  # noqa: E731
    tilted = lambda T: -0.99 <= T[2, 2] < -0.9  # noqa: E731
    assert all(g.approach is None for g in sample_grasps(pts, np.zeros((0, 3)), down))
    cands = sample_grasps(pts, np.zeros((0, 3)), tilted)
    assert cands and all(g.approach is not None for g in cands)
    a = cands[0].approach
    assert a[:2] @ np.array([-0.22, -0.22]) > 0  # the approach's horizontal part points toward the base
    assert abs(np.degrees(np.arccos(-a[2])) - 20.0) < 1e-6
    assert sample_grasps(pts, np.zeros((0, 3)), lambda T: False) == []
