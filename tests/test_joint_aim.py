"""`aim: joint` / `aim: slide` of open, close and pull: the slide line and its least stride, a door's arc
stride, the handle bar within a region that takes in the door behind it (synthetic poses and points)."""
import numpy as np

from bridgeact.geometry.articulation import Door, Hinge
from bridgeact.skills.doors import DOOR_STRIDE_RAD, DoorArcStride
from bridgeact.skills.grasp import handle_bar
from bridgeact.skills.slide import SLIDE_MAX_STRIDE_M, SLIDE_STRIDE_M, SlideAlong, slide_axis


def _T(p, R=None):
    T = np.eye(4)
    T[:3, 3] = p
    if R is not None:
        T[:3, :3] = R
    return T


def test_slide_axis_from_a_top_grasp_across_a_yawed_bar():
    yaw = np.radians(25.0)
    y = np.array([np.cos(yaw), np.sin(yaw), 0.0])  # closing axis across the bar = the slide
    z = np.array([0.0, 0.0, -1.0])
    R = np.stack([np.cross(y, z), y, z], axis=1)
    u = slide_axis(_T([0.5, 0.3, 0.15], R), np.array([0.7, 0.35, 0.1]), drawer=True)
    assert np.allclose(u, -y, atol=1e-9)  # toward the robot along the slide, not toward the base
    base = slide_axis(_T([0.5, 0.3, 0.15], R), np.array([0.7, 0.35, 0.1]), drawer=False)
    assert np.allclose(base, -np.array([0.7, 0.35, 0]) / np.linalg.norm([0.7, 0.35]))


def test_slide_along_least_stride_on_the_line_and_never_past_the_distance():
    axis, T_start = np.array([-1.0, 0.0, 0.0]), _T([0.6, 0.0, 0.1])
    flow = [_T([0.6, 0.002 * k, 0.1 + 0.01 * k]) for k in (1, 2, 3)]  # hardly toward the robot, lifting
    out = SlideAlong(lambda: (axis, T_start), +1.0, 0.15)(flow, T_start)
    assert np.isclose(out[-1][0, 3], 0.6 - SLIDE_STRIDE_M) and np.allclose(out[-1][1:3, 3], [0.0, 0.1])
    far = [_T([0.6 - 0.2 * k, 0.0, 0.1]) for k in (1, 2, 3)]
    assert np.isclose(SlideAlong(lambda: (axis, T_start), +1.0, 0.4)(far, T_start)[-1][0, 3], 0.6 - SLIDE_MAX_STRIDE_M)
    T0 = _T([0.47, 0.0, 0.1])  # 13 cm done of 15: 2 cm (+1) left
    assert np.isclose(SlideAlong(lambda: (axis, T_start), +1.0, 0.15)(far, T0)[-1][0, 3], 0.47 - 0.03)
    away = SlideAlong(lambda: (axis, T_start), -1.0, 0.15)(flow, T_start)  # close: away from the robot
    assert out[0][0, 3] < 0.6 < away[0][0, 3]


def test_door_arc_stride_turns_at_least_the_stride_toward_the_goal():
    h = Hinge(np.array([0.6, -0.15, 0.2]), np.array([0.0, 0.0, 1.0]), np.array([-1.0, 0.0, 0.0]), "side", 0.27)
    door = Door(h, 0.0, 1.0, np.eye(3))
    T0 = _T([0.545, 0.12, 0.2])
    still = [T0.copy() for _ in range(3)]
    for op, way in (("open", 1.0), ("close", -1.0)):
        d = Door(h, 0.0 if op == "open" else np.radians(60), 1.0, np.eye(3))
        out = DoorArcStride(lambda d=d: d, np.radians(35), op == "open", 0.8 if op == "open" else 0.05)(still, T0)
        r0, r1 = T0[:2, 3] - h.point[:2], out[-1][:2, 3] - h.point[:2]
        phi = np.arctan2(r0[0] * r1[1] - r0[1] * r1[0], r0 @ r1)
        assert np.isclose(phi * way * door.sign, DOOR_STRIDE_RAD, atol=1e-6), op
        assert np.isclose(np.linalg.norm(r1), np.linalg.norm(r0))


def test_handle_bar_leaves_out_the_door_behind_it():
    rng = np.random.default_rng(0)
    yaw = np.radians(20.0)
    out = np.array([-np.cos(yaw), -np.sin(yaw), 0.0])  # the front's outward normal
    along = np.array([-out[1], out[0], 0.0])
    centre = np.array([0.4, -0.2, 0.15])
    bar = centre + rng.uniform(-0.08, 0.08, (60, 1)) * along + rng.normal(0, 0.002, (60, 3))
    door = centre - 0.055 * out + rng.uniform(-0.1, 0.1, (300, 1)) * along + rng.uniform(-0.05, 0.05, (300, 1)) * [0, 0, 1.0]
    u0 = np.array([-1.0, 0.0, 0.0])  # a rough facing, 20° off
    got, u = handle_bar(np.concatenate([bar, door]), u0)
    assert np.linalg.norm(got.mean(0) - centre) < 0.01
    assert np.degrees(np.arccos(np.clip(u @ out, -1, 1))) < 5
