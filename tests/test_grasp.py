"""Grasp sampling on synthetic clouds: top-down on a cylinder, front grasps on handle bars."""
import numpy as np

from skills.grasp import GraspConfig, sample_grasps, sample_handle_grasps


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


def test_handle_grasp_approaches_from_the_front_and_closes_across_the_bar():
    y = np.linspace(-0.06, 0.06, 80)
    bar = np.stack([np.full_like(y, 0.5), y, np.full_like(y, 0.15)], axis=1)  # horizontal, along y
    posts = np.array([[0.52, -0.05, 0.15], [0.52, 0.05, 0.15], [0.54, -0.05, 0.15], [0.54, 0.05, 0.15]])
    cands = sample_handle_grasps(np.concatenate([bar, posts]), lambda T: True)
    assert cands
    T = cands[0].T_world_ee
    assert np.allclose(T[:3, 2], [1, 0, 0], atol=1e-6)  # approach +x: away from the robot, level
    assert abs(T[2, 1]) > 0.99  # fingers close vertically across a horizontal bar
    assert np.linalg.norm(T[:3, 3] - [0.5, 0.0, 0.15]) < 0.01
    assert cands[0].pregrasp(0.1)[0, 3] == T[0, 3] - 0.1  # backed off toward the robot
