"""place's carry aim and pour's wall pinch on synthetic clouds (pure numpy)."""
import numpy as np

from bridgeact.skills.ops.place import CarryOverTarget
from bridgeact.skills.ops.pour import pour_grasps
from bridgeact.skills.poses import frame


def _disc(c, r, z, n=400, seed=0):
    rng = np.random.default_rng(seed)
    a, s = rng.uniform(0, 2 * np.pi, n), np.sqrt(rng.uniform(0, 1, n)) * r
    return np.stack([c[0] + s * np.cos(a), c[1] + s * np.sin(a), np.full(n, z)], axis=1)


def _held_block(T):  # a 4 cm cube hanging 2-6 cm under the TCP
    g = np.stack(np.meshgrid(*[np.linspace(-0.02, 0.02, 5)] * 2, np.linspace(-0.06, -0.02, 5)), -1).reshape(-1, 3)
    return g + T[:3, 3]


def _hand(x, y, z):
    return frame([x, y, z], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0])


def test_carry_ends_over_the_seen_target_and_stays_above_it_until_there():
    plate = _disc((0.5, 0.3), 0.1, 0.02)
    aim = CarryOverTarget(_held_block, lambda: plate, max_shift_m=0.5)
    T0 = _hand(0.4, -0.1, 0.2)
    short = [_hand(0.4, -0.1 + 0.05 * k, 0.2 - 0.05 * k) for k in (1, 2, 3)]  # a carry down, 25 cm short
    out = aim(short, T0)
    end = _held_block(out[-1])
    assert np.linalg.norm(end[:, :2].mean(0) - plate[:, :2].mean(0)) < 1e-6  # its seen centre
    assert out[-1][2, 3] == short[-1][2, 3]  # over the plate: down as the flow goes
    mid = _held_block(out[0])  # not yet over the plate: held above its top by the clearance
    assert mid[:, 2].min() >= 0.02 + aim.clear_m - 1e-6
    capped = CarryOverTarget(_held_block, lambda: plate, max_shift_m=0.05)(short, T0)
    assert np.linalg.norm(capped[-1][:2, 3] - short[-1][:2, 3]) <= 0.05 + 1e-9
    assert CarryOverTarget(lambda T: None, lambda: plate)(short, T0) is short  # no held model: kept


def _bowl(c=(0.45, 0.0), r=0.085, h=0.045, n=900, seed=1):
    rng = np.random.default_rng(seed)
    a, z = rng.uniform(0, 2 * np.pi, n), rng.uniform(0, h, n)
    wall = np.stack([c[0] + r * np.cos(a), c[1] + r * np.sin(a), z], axis=1)
    return np.concatenate([wall, _disc(c, r - 0.01, 0.006, 200)])


def test_a_container_too_wide_to_span_is_pinched_at_its_wall_where_the_tilt_axis_crosses_it():
    bowl, basket = _bowl(), _disc((0.45, 0.3), 0.1, 0.08)
    cands = pour_grasps(bowl, basket, lambda chain: True, 110.0)
    assert cands
    g = cands[0]
    assert g.T_world_ee[2, 2] < -0.99  # from above
    off = g.T_world_ee[:2, 3] - [0.45, 0.0]
    assert abs(np.linalg.norm(off) - 0.082) < 0.01  # on the wall
    assert abs(off[1]) < 0.01  # where the tilt axis (along x: the pour goes +y) crosses it
    assert abs(abs(g.T_world_ee[:3, 1] @ [1.0, 0.0, 0.0]) - 1.0) < 1e-6  # closing radially
    assert pour_grasps(bowl, basket, lambda chain: len(chain) < 2, 110.0) == []  # the grasp out of reach: none


def test_lift_ends_at_the_goal_height_and_is_never_lowered():
    from bridgeact.skills.ops.pickup import LiftToHeight

    T0 = _hand(0.5, 0.0, 0.05)
    short = [_hand(0.5, 0.0, 0.05 + 0.04 * k) for k in (1, 2, 3)]  # the flow lifts 12 cm
    out = LiftToHeight(lambda: 0.15)(short, T0)
    assert abs(out[-1][2, 3] - 0.20) < 1e-9 and all(V[2, 3] >= W[2, 3] for V, W in zip(out, short))
    assert [V[2, 3] for V in LiftToHeight(lambda: 0.05)(short, T0)] == [W[2, 3] for W in short]  # high enough
    assert LiftToHeight(lambda: None)(short, T0) is short


def test_pour_lip_ends_over_the_targets_near_side():
    from bridgeact.geometry.shapes import pour_lip
    from bridgeact.skills.ops.pour import LipOverTarget

    cup, basket = _bowl(c=(0.5, 0.0), r=0.035, h=0.09), _disc((0.5, 0.35), 0.1, 0.08)
    T0 = _hand(0.5, 0.0, 0.1)

    def cup_at(T):
        M = T @ np.linalg.inv(T0)
        return cup @ M[:3, :3].T + M[:3, 3]

    wrong_way = [_hand(0.5 + 0.02 * k, 0.0, 0.1 + 0.03 * k) for k in (1, 2, 3)]
    out = LipOverTarget(cup_at, lambda: basket, max_shift_m=1.0)(wrong_way, T0)
    lip, goal, _ = pour_lip(cup, basket)
    M = out[-1] @ np.linalg.inv(T0)
    assert np.linalg.norm((M[:3, :3] @ lip + M[:3, 3])[:2] - goal[:2]) < 1e-6
    assert [V[2, 3] for V in out] == [W[2, 3] for W in wrong_way]  # the flow's lift kept
    capped = LipOverTarget(cup_at, lambda: basket, max_shift_m=0.05)(wrong_way, T0)
    assert np.linalg.norm(capped[-1][:2, 3] - wrong_way[-1][:2, 3]) <= 0.05 + 1e-9
    assert LipOverTarget(lambda T: None, lambda: basket)(wrong_way, T0) is wrong_way


def test_pour_tilts_about_the_lip_toward_the_target_by_a_stride_only_once_over_it():
    from bridgeact.geometry.shapes import pour_lip
    from bridgeact.skills.ops.pour import TiltAboutLip

    cup, basket = _bowl(c=(0.5, 0.0), r=0.035, h=0.09), _disc((0.5, 0.35), 0.1, 0.08)
    Tu = _hand(0.5, 0.0, 0.1)  # upright, at the step's start

    def cup_at(T):
        M = T @ np.linalg.inv(Tu)
        return cup @ M[:3, :3].T + M[:3, 3]

    lip, goal, d = pour_lip(cup, basket)
    tilt = TiltAboutLip(cup_at, lambda: basket, lambda: Tu, angle_deg=110.0, stride_deg=30.0)
    T0 = Tu.copy()
    T0[:3, 3] += goal - lip  # the lip at its goal, upright
    still = [T0.copy() for _ in range(3)]  # a flow that hardly tilts
    out = tilt(still, T0)
    up = out[-1][:3, :3] @ Tu[:3, :3].T[:, 2]
    assert abs(np.degrees(np.arctan2(up @ d, up[2])) - 30.0) < 1e-6  # one stride, toward the target
    M = out[-1] @ np.linalg.inv(Tu)
    assert np.linalg.norm(M[:3, :3] @ lip + M[:3, 3] - goal) < 1e-6  # about the lip: it stays at its goal
    again = tilt(still, out[-1])  # from 30°: on to 60°, and never past `angle_deg`
    up = again[-1][:3, :3] @ Tu[:3, :3].T[:, 2]
    assert abs(np.degrees(np.arctan2(up @ d, up[2])) - 60.0) < 1e-6
    far = [W.copy() for W in still]
    for W in far:
        W[0, 3] += 0.1  # the lip 10 cm beside its goal: no tilt
    assert all(np.allclose(V[:3, :3], Tu[:3, :3]) for V in tilt(far, T0))
    assert TiltAboutLip(cup_at, lambda: basket, lambda: None, 110.0)(still, T0) is still
