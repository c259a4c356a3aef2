"""The aim constraints on synthetic points: cut's blade through the seen fruit (`BladeThroughTarget`,
`StrokeThrough`),
hang_on's ring along the hang's path (`RingAlongHang`) and on the peg's line (`RingOntoPeg`), and which constraints each subtree carries."""
import numpy as np
import pytest

from bridgeact.spec import ObjectSpec, Step
from bridgeact.skills.poses import frame
from tests.test_grasp import _synthetic_hook, _synthetic_mug
from tests.test_recovery import _ctx


def _knife() -> np.ndarray:
    """A knife along +x resting on its edge: a wide 10 cm handle (x 0.30–0.40) and a thin 12 cm blade (0.40–0.52)."""
    rng = np.random.default_rng(1)
    handle = np.c_[rng.uniform(0.30, 0.40, 300), rng.uniform(-0.01, 0.01, 300), rng.uniform(0.0, 0.02, 300)]
    blade = np.c_[rng.uniform(0.40, 0.52, 300), rng.uniform(-0.001, 0.001, 300), rng.uniform(0.0, 0.04, 300)]
    return np.concatenate([handle, blade])


def _fruit(c: tuple[float, float]) -> np.ndarray:
    rng = np.random.default_rng(2)
    v = rng.normal(size=(400, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    return v * 0.04 + [c[0], c[1], 0.04]


def _held(points: np.ndarray, T0: np.ndarray):
    model = (T0[:3, :3].T @ (points - T0[:3, 3]).T).T  # the grasp-time model, TCP frame

    def at(T: np.ndarray) -> np.ndarray:
        return (T[:3, :3] @ model.T).T + T[:3, 3]

    return at


def test_blade_through_target_shifts_the_stroke_across_the_blade_onto_the_seen_centre():
    from bridgeact.skills.ops.cut import BladeThroughTarget

    T0 = frame([0.35, 0.0, 0.12], [0, 0, -1.0], [0, 1.0, 0])  # top-down over the handle, T_world_ee
    at = _held(_knife() + [0, 0, 0.1], T0)
    fruit = _fruit((0.47, 0.025))  # 2.5 cm beside the blade's plane (y 0), mid-blade
    W = [T0.copy() for _ in range(3)]
    for k, V in enumerate(W):
        V[:3, 3] += [0.01 * (k + 1), 0.0, -0.03 * (k + 1)]  # the flow's stroke: along the blade and down
    out = BladeThroughTarget(at, lambda: fruit)(W, T0)
    for k, (V, Wk) in enumerate(zip(out, W)):
        d = V[:3, 3] - Wk[:3, 3]
        assert abs(d[0]) < 2e-4 and abs(d[2]) < 1e-9  # along the blade and down: the flow's
        assert d[1] == pytest.approx(0.025 * (k + 1) / 3, abs=0.004)  # across: ramped onto the centre
        assert np.allclose(V[:3, :3], Wk[:3, :3])  # no turn
    capped = BladeThroughTarget(at, lambda: fruit, max_shift_m=0.01)(W, T0)[-1]
    assert capped[1, 3] - W[-1][1, 3] == pytest.approx(0.01, abs=1e-4)
    # the fruit under the heel (x 0.40 at the last waypoint's start): the knife is moved back until its
    # centre is 30 % along the blade; mid-blade it is left where the flow put it (above)
    heel = BladeThroughTarget(at, lambda: _fruit((0.40 + 0.03, 0.0)))(W, T0)
    assert heel[-1][0, 3] - W[-1][0, 3] == pytest.approx(-(0.3 * 0.12 - 0.0), abs=0.006)
    assert BladeThroughTarget(at, lambda: None)(W, T0) == W  # no fruit seen: the flow's waypoints
    assert BladeThroughTarget(lambda T: None, lambda: fruit)(W, T0) == W  # no knife held


def test_blade_through_target_comes_onto_a_far_fruit_from_above_it():
    from bridgeact.skills.ops.cut import BladeThroughTarget

    T0 = frame([0.35, 0.0, 0.03], [0, 0, -1.0], [0, 1.0, 0])  # the knife just lifted off the table
    at = _held(_knife() + [0, 0, 0.01], T0)
    fruit = _fruit((0.47, 0.15))  # 15 cm beside the blade's plane: beyond one prediction's 5 cm shift
    top = float(np.percentile(fruit[:, 2], 95))
    W = [T0.copy() for _ in range(3)]
    for k, V in enumerate(W):
        V[:3, 3] += [0.0, 0.01 * (k + 1), 0.0]  # the flow carries the knife sideways, low
    out = BladeThroughTarget(at, lambda: fruit)(W, T0)
    assert len(out) == 3
    for V, Wk in zip(out, W):
        assert at(V)[:, 2].min() == pytest.approx(top + 0.01, abs=1e-6)  # the blade raised over the fruit's top
        assert np.allclose(V[:3, :3], Wk[:3, :3])
    near = _fruit((0.47, 0.06))  # within reach of this prediction's shift: onto it from above, then down
    out = BladeThroughTarget(at, lambda: near)(W, T0)
    clear = float(np.percentile(near[:, 2], 95)) + 0.01
    assert len(out) == 4  # the first waypoint over the fruit (the second) is preceded by the same pose raised
    assert at(out[0])[:, 2].min() == pytest.approx(clear, abs=1e-6)  # the first still beside it: raised
    assert at(out[1])[:, 2].min() == pytest.approx(clear, abs=1e-6)
    assert np.allclose(out[1][:2, 3], out[2][:2, 3]) and out[2][2, 3] == pytest.approx(W[1][2, 3])


def test_stroke_through_lowers_a_shallow_stroke_over_the_fruit_by_a_stride_down_to_the_cut_depth():
    from bridgeact.skills.ops.cut import StrokeThrough

    knife, fruit = _knife(), _fruit((0.46, 0.0))  # the fruit under the blade; its top 8 cm, the table at 0
    T0 = frame([0.35, 0.0, 0.10], [0, 0, -1.0], [0, 1.0, 0])
    lifted = knife + [0, 0, 0.06]  # the blade's edge 6 cm up, over the fruit
    at = _held(lifted, T0)
    shallow = [T0.copy() for _ in range(3)]
    for k, V in enumerate(shallow):
        V[2, 3] -= 0.005 * (k + 1)  # the flow's stroke: 1.5 cm down
    out = StrokeThrough(at, lambda: fruit, lambda: 0.0, stride_m=0.03)(shallow, T0)
    assert at(out[-1])[:, 2].min() == pytest.approx(lifted[:, 2].min() - 0.03, abs=1e-6)  # a stride down
    assert [V[2, 3] for V in out] == sorted(V[2, 3] for V in out)[::-1]  # ramped down
    deep = StrokeThrough(at, lambda: fruit, lambda: 0.0, stride_m=0.2)(shallow, T0)
    goal = 0.1 * (np.percentile(fruit[:, 2], 95) - 0.0)
    assert at(deep[-1])[:, 2].min() == pytest.approx(goal, abs=1e-6)  # never deeper than the cut-through height
    beside = StrokeThrough(at, lambda: _fruit((0.46, 0.3)), lambda: 0.0)(shallow, T0)
    assert all(np.allclose(a, b) for a, b in zip(beside, shallow))  # not over the fruit: the flow's
    assert StrokeThrough(at, lambda: fruit, lambda: None)(shallow, T0) == shallow
    sliding = [V.copy() for V in shallow]
    for k, V in enumerate(sliding):
        V[0, 3] += 0.01 * (k + 1)  # still carried 3 cm along: not pressed down yet
    assert all(np.allclose(a, b) for a, b in zip(StrokeThrough(at, lambda: fruit, lambda: 0.0)(sliding, T0), sliding))


def test_slide_along_moves_the_hand_the_steps_way_by_the_flows_travel():
    from bridgeact.skills.constraints import PushAlong, slide_in_plane

    T0 = frame([0.6, 0.1, 0.03], [0, 0, -1.0], [1.0, 0, 0])
    W = [T0.copy() for _ in range(3)]
    for k, V in enumerate(W):
        V[:3, 3] += [0.03 * (k + 1), 0.0, 0.02 * k]  # the flow pushes away from the robot and lifts
    out = PushAlong(lambda: np.array([0.0, -1.0, 0.0]))(W, T0)  # the step asks: right
    for k, V in enumerate(out):
        assert np.allclose(V[:3, 3], T0[:3, 3] + [0.0, -0.03 * (k + 1), 0.0])
        assert np.allclose(V[:3, :3], T0[:3, :3])
    flat = PushAlong(lambda: None)(W, T0)  # no direction: the slide in the plane
    assert all(np.allclose(a, b) for a, b in zip(flat, slide_in_plane(W, T0)))


def test_ring_onto_peg_holds_the_hole_on_the_pegs_line_and_leaves_how_far_along_to_the_flow():
    from bridgeact.skills.ops.hang_on import RingOntoPeg
    from bridgeact.geometry.hang import along_peg, mug_handle, peg_geometry, threading_height

    mug, hook = _synthetic_mug(90.0), _synthetic_hook(180.0)  # ring's hole axis along x, peg toward −x
    P, H0 = peg_geometry(hook), mug_handle(mug)
    T0 = frame([0.5, 0.0, 0.09], [0, 0, -1.0], [1.0, 0, 0])
    at = _held(mug, T0)
    # the hole 4 cm beyond the tip, 1.5 cm beside the peg and 1.5 cm low, moving toward the post
    start = P.tip + P.direction * 0.04 + [0, 0.015, 0]
    start[2] = threading_height(P) - 0.015
    lift = start - H0.hole
    W = [T0.copy() for _ in range(3)]
    for k, V in enumerate(W):
        V[:3, 3] += lift - P.direction * 0.015 * (k + 1)  # tip-relative 2.5, 1, −0.5 cm: short of the stopper
    out = RingOntoPeg(at, lambda: hook)(W, T0)
    for k, (V, Wk) in enumerate(zip(out, W)):
        hole = mug_handle(at(V)).hole
        s, lat = along_peg(hole, P)
        s_flow, _ = along_peg(Wk[:3, 3] - T0[:3, 3] + H0.hole, P)
        assert s == pytest.approx(s_flow, abs=0.003)  # as far along as the flow took it
        left = 1 - (k + 1) / 3
        assert lat == pytest.approx(0.015 * left, abs=0.003)  # across: ramped onto the axis
        assert hole[2] - threading_height(P) == pytest.approx(-0.015 * left, abs=0.003)
    far = [V.copy() for V in W]
    for V in far:
        V[2, 3] += 0.1  # 10 cm above: outside the capture zone
    assert all(np.allclose(a, b) for a, b in zip(RingOntoPeg(at, lambda: hook)(far, T0), far))
    assert RingOntoPeg(at, lambda: None)(W, T0) == W


def test_ring_along_hang_carries_the_hole_along_the_hangs_path_at_least_a_stride():
    from bridgeact.skills.ops.hang_on import RingAlongHang
    from bridgeact.geometry.hang import hang_keypoints, mug_handle, peg_geometry

    mug, hook = _synthetic_mug(90.0), _synthetic_hook(180.0)
    P, H0 = peg_geometry(hook), mug_handle(mug)
    T0 = frame([0.5, 0.0, 0.09], [0, 0, -1.0], [1.0, 0, 0])
    at = _held(mug, T0)
    g1 = hang_keypoints(H0, P)[0][0]  # the path's first leg: straight up over the stopper
    away = [T0.copy() for _ in range(3)]
    for k, V in enumerate(away):
        V[1, 3] -= 0.02 * (k + 1)  # a flow that carries the mug away, sideways
    out = RingAlongHang(at, lambda: hook, stride_m=0.06)(away, T0)
    up = (g1 - H0.hole) / np.linalg.norm(g1 - H0.hole)
    for k, V in enumerate(out):
        hole = mug_handle(at(V)).hole
        assert hole == pytest.approx(H0.hole + up * 0.02 * (k + 1), abs=0.003)  # on the path, 6 cm in all
    fast = [T0.copy() for _ in range(3)]
    for k, V in enumerate(fast):
        V[:3, 3] += up * 0.03 * (k + 1)  # the flow's own 9 cm along the first leg: its pace kept
    assert mug_handle(at(RingAlongHang(at, lambda: hook, stride_m=0.06)(fast, T0)[-1])).hole == \
        pytest.approx(H0.hole + up * 0.09, abs=0.003)
    assert RingAlongHang(at, lambda: None)(away, T0) == away


_SCENES = {  # op → (tool, target, their specs)
    "hang_on": ("mug", "hook", [ObjectSpec("mug", "mug", (0.45, -0.15, 0), (1, 1, 1), "white"),
                                ObjectSpec("hook", "hook", (0.68, 0.12, 0), (0.5, 0.5, 0.5), "gray")]),
    "cut": ("knife", "apple", [ObjectSpec("knife", "knife", (0.4, -0.2, 0), (1, 1, 1), "gray"),
                               ObjectSpec("apple", "fruit", (0.5, 0.1, 0), (1, 1, 1), "red")]),
}


@pytest.mark.parametrize("op, params, kinds", [
    ("hang_on", {}, ("RingAlongPeg", "RingAlongHang", "RingOntoPeg")),
    ("hang_on", {"heading": "flow"}, ("RingAlongHang", "RingOntoPeg")),
    ("hang_on", {"aim": "flow", "approach": "flow"}, ("RingAlongPeg",)),
    ("hang_on", {"heading": "flow", "aim": "flow", "approach": "flow"}, ()),
    ("cut", {}, ("BladeThroughTarget", "StrokeThrough")), ("cut", {"stroke": "flow"}, ("BladeThroughTarget",)),
    ("cut", {"aim": "flow", "stroke": "flow"}, ())])
def test_each_subtree_carries_its_perception_constraints_unless_asked_for_the_flows(op, params, kinds):
    from bridgeact.skills.closed_loop import FollowWaypoints
    from bridgeact.skills.constraints import Chain
    from bridgeact.skills.tree import build_tree

    tool, target, specs = _SCENES[op]
    ctx = _ctx()
    ctx.objects.update({o.id: o.scene_object() for o in specs})
    root = build_tree(ctx, [Step("grasp", tool), Step(op, target, tool, params=params)])
    execute = [n for n in root.iterate() if isinstance(n, FollowWaypoints)]
    assert execute  # hang_on: the step and its regrasp retry
    for e in execute:
        parts = e.constrain.parts if isinstance(e.constrain, Chain) else () if e.constrain is None else (e.constrain,)
        assert tuple(type(c).__name__ for c in parts) == kinds


def test_hang_path_lines_a_ring_up_in_front_of_the_tip_rather_than_lifting_it_over_the_stopper_again():
    from dataclasses import replace

    from bridgeact.skills.ops.hang_on import hang_path
    from bridgeact.geometry.hang import hang_keypoints, mug_handle, peg_geometry, rest_point, threading_height

    mug, hook = _synthetic_mug(90.0), _synthetic_hook(180.0)
    P, H0 = peg_geometry(hook), mug_handle(mug)
    near = P.tip + P.direction * 0.03 + np.cross([0, 0, 1.0], P.direction) * 0.02  # 3 cm out, 2 cm beside
    near[2] = threading_height(P)
    H = replace(H0, hole=near)
    assert max(g[2] for g, _ in hang_keypoints(H, P)) > near[2] + 0.04  # the hang's next leg lifts it again
    path = hang_path(H, P)
    assert max(g[2] for g in path) <= near[2] + 1e-9  # lined up at threading height, then in and down
    assert path[-1] == pytest.approx(rest_point(H, P))
    far = replace(H0, hole=near + [0, 0, 0.1])
    assert [list(g) for g in hang_path(far, P)] == [list(g) for g, _ in hang_keypoints(far, P)]
