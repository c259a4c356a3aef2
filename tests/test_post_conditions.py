"""Post-conditions of the op plugins (`FlowOp.post_condition`) on a fake robot: how far the hand must go,
how low and where a cut's blade must come."""
from types import SimpleNamespace

import numpy as np
import pytest

from bridgeact.skills.registry import OPS
from bridgeact.skills.state import StepState
from bridgeact.spec import Step


def _post_condition(op, ctx, step, state):
    return OPS.get(op).post_condition(ctx, state, step)


class _Robot:
    def __init__(self) -> None:
        self.T = np.eye(4)

    def tcp(self) -> np.ndarray:
        return self.T

    def gripper_width(self) -> float:
        return 0.02  # holding the handle


def _ctx(kind: str) -> SimpleNamespace:
    return SimpleNamespace(robot=_Robot(), objects={"d": SimpleNamespace(type=kind, color_name="brown")},
                           text=lambda oid: f"brown {kind}")


@pytest.mark.parametrize("op,sign", [("open", +1.0), ("pull", +1.0), ("close", -1.0)])
def test_drawer_needs_ninety_percent_or_the_stop(op, sign):
    ctx = _ctx("drawer")
    state = StepState(0, T_start=np.eye(4), target0=np.array([0.7, 0.0, 0.1]))  # toward the robot = -x
    params = {"distance_m": 0.15} if op == "pull" else {}  # a drawer's open / close: DRAWER_TRAVEL_M (15 cm)
    check = _post_condition(op, ctx, Step(op=op, target="d", params=params), state)

    def hand_at(d: float) -> str | None:
        ctx.robot.T = np.eye(4)
        ctx.robot.T[0, 3] = -sign * d  # d metres toward (open) or away from (close) the robot
        return check()

    assert hand_at(0.12) is not None and "13.5 cm or the stop" in hand_at(0.12)  # 80 %: not yet
    assert hand_at(0.136) is None
    state.blocked = True  # the drawer stopped the hand
    assert hand_at(0.08) is None and hand_at(0.07) is not None


def test_pulled_block_keeps_eighty_percent():
    ctx = _ctx("block")
    state = StepState(0, T_start=np.eye(4), target0=np.array([0.5, 0.0, 0.02]))
    check = _post_condition("pull", ctx, Step(op="pull", target="d", params={"distance_m": 0.1}), state)
    ctx.robot.T[0, 3] = -0.081
    assert check() is None
    ctx.robot.T[0, 3] = -0.079
    assert "need 8.0 cm" in check()


def test_cut_needs_the_blade_low_and_through_the_fruit():
    blade = np.c_[np.linspace(-0.05, 0.05, 21), np.zeros(21), np.zeros(21)]  # edge along x, in the TCP frame
    ctx = _ctx("fruit")
    ctx.read = lambda key: ("knife", blade) if key == "/held_model" else None
    state = StepState(0, T_start=np.eye(4), target0=np.array([0.5, 0.0, 0.03]), target_bottom=0.0,
                      target_radius=0.03)
    check = _post_condition("cut", ctx, Step(op="cut", target="d", tool="knife"), state)

    def blade_at(x: float, y: float, z: float) -> str | None:
        ctx.robot.T = np.eye(4)
        ctx.robot.T[:3, 3] = [x, y, z]
        return check()

    assert "blade at" in blade_at(0.5, 0.0, 0.05)  # still above
    assert blade_at(0.5, 0.0, 0.01) is None  # down through the centre
    assert blade_at(0.5, 0.025, 0.01) is None  # off-centre but inside the footprint
    assert "beside" in blade_at(0.5, 0.06, 0.01)  # down next to it
    # a stroke, not a state: once the blade passed low through the fruit at a waypoint, lifting it after holds
    T_low = np.eye(4)
    T_low[:3, 3] = [0.5, 0.0, 0.01]
    state.tcp_reached = [T_low]
    assert blade_at(0.5, 0.0, 0.08) is None
    T_beside = T_low.copy()
    T_beside[1, 3] = 0.06
    state.tcp_reached = [T_beside]  # low only beside it: the current pose's reason is reported
    assert "blade at" in blade_at(0.5, 0.0, 0.08)


def test_cut_goes_through_to_the_support_plane():
    """With the table seen, "low" is CUT_THROUGH of the fruit's seen height above it, not the fruit's lowest
    seen point (which a camera looking down sees 1-2 cm up its side)."""
    from bridgeact.skills.ops.cut import CUT_THROUGH

    blade = np.c_[np.linspace(-0.05, 0.05, 21), np.zeros(21), np.zeros(21)]
    ctx = _ctx("fruit")
    ctx.read = lambda key: ("knife", blade) if key == "/held_model" else None
    state = StepState(0, T_start=np.eye(4), target0=np.array([0.5, 0.0, 0.03]), target_bottom=0.015,
                      target_top=0.06, target_radius=0.03, support_z=0.0)
    check = _post_condition("cut", ctx, Step(op="cut", target="d", tool="knife"), state)
    need = (1.0 - CUT_THROUGH) * 0.06

    def blade_at(z: float) -> str | None:
        ctx.robot.T = np.eye(4)
        ctx.robot.T[:3, 3] = [0.5, 0.0, z]
        return check()

    assert "blade at" in blade_at(need + 0.003)  # would pass the fallback (lowest seen point + 1.2 cm)
    assert blade_at(need - 0.001) is None
    state.support_z = None  # no plane seen: the fruit's lowest seen point + 1.2 cm
    assert blade_at(0.025) is None


def test_support_z_is_the_table_under_the_fruit():
    from bridgeact.skills.ops.cut import support_z as _support_z

    class Obs:
        def points(self, stride: int = 1):
            g = np.stack(np.meshgrid(np.linspace(0.2, 0.8, 60), np.linspace(-0.3, 0.3, 60)), -1).reshape(-1, 2)
            table = np.c_[g, np.full(len(g), 0.002)]
            return table, np.zeros_like(table)

    assert abs(_support_z(Obs(), np.array([0.5, 0.0])) - 0.002) < 1e-3
