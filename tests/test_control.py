"""Ruckig streaming controller: limits respected, IK accuracy, unreachable targets."""
import numpy as np
import pytest

from bridgeact.runtime.control import Limits, Unreachable
from bridgeact.spec import Scenario
from bridgeact.runtime.world import World


@pytest.fixture(scope="module")
def world():
    w = World(Scenario("empty", []), seed=0, renderer="tiny")
    yield w
    w.close()


def test_limits_validate():
    with pytest.raises(ValueError, match="`v_lin` must be a positive"):
        Limits(v_lin=0.0)


def test_streamed_motion_respects_velocity_and_acceleration_limits(world):
    c, L = world.controller, world.controller.limits
    T = world.robot.tcp()
    T[:3, 3] += [0.1, 0.15, -0.1]
    c.set_speed(1.0)
    c.set_target(T)
    pos, n = [], 0
    while not c.done and n < 2000:
        world.step()
        pos.append(c.commanded()[:3, 3].copy())
        n += 1
    assert c.done
    v = np.diff(np.array(pos), axis=0) / world.dt
    a = np.diff(v, axis=0) / world.dt
    assert np.abs(v).max() <= L.v_lin * 1.01
    assert np.abs(a).max() <= L.a_lin * 1.05
    world.settle(0.5)
    # refined IK + joint control land the real TCP within a millimetre of the target
    assert np.linalg.norm(world.robot.tcp()[:3, 3] - T[:3, 3]) < 1e-3


def test_retarget_mid_motion_is_smooth(world):
    c = world.controller
    T0 = world.robot.tcp()
    T1, T2 = T0.copy(), T0.copy()
    T1[:3, 3] += [0.15, 0.0, 0.0]
    T2[:3, 3] += [0.0, -0.15, 0.05]
    c.set_target(T1)
    pos = []
    for k in range(400):
        if k == 60:
            c.set_target(T2)  # a new streamed target while moving
        world.step()
        pos.append(c.commanded()[:3, 3].copy())
    v = np.diff(np.array(pos), axis=0) / world.dt
    a = np.diff(v, axis=0) / world.dt
    assert np.abs(a).max() <= c.limits.a_lin * 1.05  # no velocity jump at the switch
    assert np.linalg.norm(pos[-1] - T2[:3, 3]) < 1e-3


def test_unreachable_target_fails_with_reason(world):
    T = world.robot.tcp()
    T[:3, 3] = [1.6, 0.0, 0.3]
    with pytest.raises(Unreachable, match="out of reach"):
        world.controller.set_target(T)


def test_ik_refines_to_a_millimetre(world):
    T = world.robot.tcp()
    T[:3, 3] += [0.05, -0.1, -0.15]
    res = world.robot.ik(T)
    assert res.ok and res.pos_err_m <= 1e-3


def test_a_target_it_holds_with_round_off_velocity_does_not_fail(world):
    """Ruckig's synchronisation raises on a target equal to the current pose with 1e-17 velocities (the
    input a hold after a reached phase gives it); the controller flushes the round-off and finishes."""
    c = world.controller
    c.reset_to_robot()
    T = c.commanded()
    c.set_target(T, check=False)
    c.inp.current_velocity = [0, 0, -2.775557561562891e-17, 2.220446049250313e-16, 7.7e-31, -7.66e-17]
    for _ in range(5):
        world.step()
    assert c.done and np.linalg.norm(c.commanded()[:3, 3] - T[:3, 3]) < 1e-9
