"""FollowWaypoints' reach and mechanism constraints (fake robot): a placed object turned about the vertical when
the arm cannot follow the predicted orientation, a held drawer kept in the horizontal plane; --flow options."""
import numpy as np
import py_trees
import pytest
from scipy.spatial.transform import Rotation

from bridgeact.skills.closed_loop import FollowWaypoints, Progress
from bridgeact.skills.context import SkillContext
from bridgeact.skills.registry import OPS
from bridgeact.skills.state import StepState
from bridgeact.spec import SceneObject


class YawLimitedRobot:
    """Reaches a pose far out (x > 0.75 m) only when its TCP yaw is within `max_yaw_deg` of `yaw0_deg`."""

    def __init__(self, yaw0_deg: float, max_yaw_deg: float = 15.0):
        self.sim_time, self.yaw0, self.max_yaw = 0.0, yaw0_deg, max_yaw_deg
        self.moves = []

    def _yaw(self, T):
        return np.degrees(np.arctan2(T[1, 0], T[0, 0]))

    def reachable_chain(self, Ts):
        return all(T[0, 3] <= 0.75 or abs((self._yaw(T) - self.yaw0 + 180) % 360 - 180) <= self.max_yaw
                   for T in Ts)

    def move_to(self, T, speed=1.0, check=True):
        self.moves.append(T.copy())

    def tcp(self):
        return np.eye(4)

    def gripper_width(self):
        return 0.04


def _flow(n=16, T=4):
    """(Nq, T, 3): the held set (rows 0..n-1) carried +x by 10 cm per frame, no turn."""
    rng = np.random.default_rng(0)
    p0 = rng.normal(scale=0.02, size=(n, 3)) + [0.5, 0.0, 0.1]
    return np.stack([p0 + [0.1 * t, 0, 0] for t in range(T)], axis=1).astype(np.float32)


@pytest.fixture(autouse=True)
def clean_blackboard():
    py_trees.blackboard.Blackboard.clear()


def _execute(robot):
    objs = {"cup": SceneObject("cup", "cup", "red")}
    ctx = SkillContext(robot=robot, grounder=None, flow=None, objects=objs)
    bb = py_trees.blackboard.Client(name="test")
    for k in ("/held", "/held_model"):
        bb.register_key(key=k, access=py_trees.common.Access.WRITE)
    T0 = np.eye(4)
    T0[:3, 3] = [0.5, 0.0, 0.1]
    state = StepState(0, flow=_flow(), flow_rows=np.arange(16), T_flow0=T0)
    bb.set("/held", "cup")
    bb.set("/held_model", ("cup", np.array([[0.03, 0.0, 0.0], [0.05, 0.0, 0.0]])))  # centre 4 cm along x_ee
    ex = FollowWaypoints(ctx, state, OPS.get("place"), constrain=None, horizon=4)
    ex._load()
    return ex


def test_reachable_waypoints_are_kept():
    ex = _execute(YawLimitedRobot(0.0))
    assert [round(float(W[0, 3]), 3) for W in ex.waypoints] == [0.6, 0.7, 0.8]
    assert all(np.allclose(W[:3, :3], np.eye(3)) for W in ex.waypoints)


def test_unreachable_orientation_turns_the_held_object_about_its_centre():
    ex = _execute(YawLimitedRobot(-40.0))  # the arm reaches only hands yawed ≈ −40°
    last = ex.waypoints[-1]
    yaw = Rotation.from_matrix(last[:3, :3]).as_euler("xyz", degrees=True)[2]
    assert yaw == pytest.approx(-40.0)
    # the held object's centre (4 cm along x_ee) ends where the flow put it: x = 0.8 + 0.04
    centre = last[:3, :3] @ [0.04, 0.0, 0.0] + last[:3, 3]
    assert centre == pytest.approx([0.84, 0.0, 0.1], abs=1e-6)


def test_other_ops_keep_their_orientation():
    ex = _execute(YawLimitedRobot(-40.0))
    ex.plugin = OPS.get("pour")  # not `yaw_free`
    ex._load()
    assert all(np.allclose(W[:3, :3], np.eye(3), atol=1e-6) for W in ex.waypoints)  # float32 Kabsch, no filter


def test_a_held_drawer_slides_in_the_horizontal_plane():
    from bridgeact.skills.constraints import slide_in_plane

    T0 = np.eye(4)
    T0[:3, 3] = [0.5, 0.0, 0.2]
    W = np.eye(4)
    W[:3, :3] = Rotation.from_euler("x", 20, degrees=True).as_matrix()
    W[:3, 3] = [0.4, 0.02, 0.26]  # pulled 10 cm, lifted 6 cm and turned (the demo's let-go-and-lift)
    (V,) = slide_in_plane([W], T0)
    assert V[:3, 3] == pytest.approx([0.4, 0.02, 0.2])
    assert np.allclose(V[:3, :3], np.eye(3))


def test_flow_spec_options():
    from bridgeact.flow.base import parse_flow_spec
    from bridgeact.runtime.regress import parse_variant

    assert parse_flow_spec("diffusion:aggregate=medoid,n_samples=8") == ("diffusion", {"aggregate": "medoid", "n_samples": 8})
    assert parse_flow_spec("runs/a.safetensors") == ("runs/a.safetensors", {})
    with pytest.raises(ValueError, match="key=value"):
        parse_flow_spec("diffusion:aggregate=medoid,8")
    base = {"policy": "affordance", "grounder": "rgbd", "flow": "keypoint", "embodiment": "franka"}
    v = parse_variant("flow=diffusion:aggregate=medoid,n_samples=8,policy=scripted", base)
    assert v["flow"] == "diffusion:aggregate=medoid,n_samples=8" and v["policy"] == "scripted"
    with pytest.raises(ValueError):
        parse_variant("grounder=rgbd,n_samples=8", base)


def test_a_held_door_turns_about_its_hinge():
    from bridgeact.skills.constraints import about_hinge

    T0 = np.eye(4)
    T0[:3, 3] = [0.5, 0.0, 0.2]  # the handle, 30 cm from a vertical hinge at y = 0.3
    point, axis = np.array([0.5, 0.3, 0.0]), np.array([0.0, 0.0, 1.0])
    W = np.eye(4)
    W[:3, 3] = [0.42, 0.0, 0.25]  # the learned flow pulls straight back and up
    (V,) = about_hinge([W], T0, point, axis, np.radians(35))
    phi = np.arctan2(-0.3 * 0.08, 0.3 * 0.3)  # signed angle about z from (0, -0.3) to (-0.08, -0.3)
    c, s_ = np.cos(phi), np.sin(phi)
    assert V[:2, 3] == pytest.approx(point[:2] + np.array([[c, -s_], [s_, c]]) @ [0.0, -0.3])  # on the arc
    assert V[2, 3] == pytest.approx(0.2)  # the height along the hinge is kept
    assert Rotation.from_matrix(V[:3, :3]).as_euler("xyz")[2] == pytest.approx(phi)  # the hand turns with the door
    (C,) = about_hinge([W], T0, point, axis, np.radians(5))  # capped turn
    assert abs(Rotation.from_matrix(C[:3, :3]).as_euler("xyz")[2]) == pytest.approx(np.radians(5))


def test_unknown_flow_option_is_bad_input():
    from bridgeact.runtime.cli import BadInput, _flow_name

    assert _flow_name("keypoint:carry_clearance_m=0.07") == "keypoint"
    with pytest.raises(BadInput, match="no option `foo`"):
        _flow_name("keypoint:foo=1")


def test_turning_in_place_is_progress():
    ex = _execute(YawLimitedRobot(0.0))
    progress = Progress(ex.ctx, ex.state, max_replans=4)
    before = np.eye(4)
    for deg, moved in ((2.0, False), (6.0, True)):  # the pour turning the hand over the bowl, not moving it
        T = np.eye(4)
        T[:3, :3] = Rotation.from_euler("y", deg, degrees=True).as_matrix()
        T[:3, 3] = [0.005, 0.0, 0.0]
        ex.state.starts = [before, T]
        assert progress._progressed(before) is moved
    T = np.eye(4)
    T[:3, 3] = [0.02, 0.0, 0.0]
    ex.state.starts = [before, T]
    assert progress._progressed(before)


def _noisy_turn(deg: float = 6.0, noise: float = 0.008):
    """(Nq, 2, 3): a 4 cm-wide held set turned `deg` about z in place, under flow noise that makes the turn
    insignificant against the rigid fit's residual (rotation_snr 2)."""
    rng = np.random.default_rng(1)
    p0 = rng.uniform(-0.04, 0.04, (96, 3)) + [0.5, 0.0, 0.1]
    R = Rotation.from_euler("z", deg, degrees=True).as_matrix()
    p1 = (p0 - p0.mean(0)) @ R.T + p0.mean(0) + rng.normal(0, noise, p0.shape)
    return np.stack([p0, p1], axis=1).astype(np.float32)


@pytest.mark.parametrize("op, turns", [("place", False), ("hang_on", False), ("pour", True)])
def test_a_pours_small_noisy_turn_is_kept(op, turns):
    from bridgeact.skills.registry import op_spec

    assert op_spec(op).turns is turns
    ex = _execute(YawLimitedRobot(0.0))
    ex.plugin = OPS.get(op)
    ex.state.flow, ex.state.flow_rows, ex.state.T_flow0 = _noisy_turn(), np.arange(96), np.eye(4)
    ex.get = lambda k: {"/held": "cup", "/held_model": None}[k]
    ex._load()
    turn = np.degrees(Rotation.from_matrix(ex.waypoints[-1][:3, :3]).magnitude())
    assert (turn > 4.0) if turns else (turn == pytest.approx(0.0, abs=1e-6))


@pytest.mark.parametrize("relaxable", [True, False])
def test_an_aim_the_arm_cannot_follow_is_dropped_a_mechanisms_is_not(relaxable):
    """A relaxable constraint (an aim, a heading) whose waypoints are out of reach gives the flow's own
    for that prediction; a mechanism's (a door's arc, a drawer's plane) is kept: the hand cannot leave it."""
    class Sideways:  # shifts every waypoint 2 m to the side: beyond any arm's reach
        def __init__(self):
            self.relaxable = relaxable

        def __call__(self, waypoints, T0):
            out = [W.copy() for W in waypoints]
            for W in out:
                W[1, 3] += 2.0
            return out

    class ShortArm(YawLimitedRobot):
        def reachable_chain(self, Ts):
            return all(abs(T[1, 3]) < 1.0 for T in Ts)

    ex = _execute(ShortArm(0.0))
    ex.constrain = Sideways()
    ex._load()
    ys = [round(float(W[1, 3]), 3) for W in ex.waypoints]
    assert ys == ([0.0] * 3 if relaxable else [2.0] * 3)


def test_the_trace_shows_the_flows_tcp_path_and_the_executed_one():
    """Rerun: /world/tcp_plan/step<i>/flow (the waypoints the flow gave) and …/executed (after constraints)."""
    class Tracer:
        def __init__(self):
            self.flows = {}

        def log_flow(self, entity, flow, color=None):
            self.flows[entity] = np.asarray(flow)

        def log_event(self, *a, **k):
            pass

    ex = _execute(YawLimitedRobot(0.0))
    ex.ctx.tracer = Tracer()
    ex.constrain = lambda Ws, T0: [W + np.array([[0, 0, 0, 0], [0, 0, 0, 0.05], [0, 0, 0, 0], [0, 0, 0, 0]]) for W in Ws]
    ex._load()
    own, done = ex.ctx.tracer.flows["/world/tcp_plan/step0/flow"], ex.ctx.tracer.flows["/world/tcp_plan/step0/executed"]
    assert own.shape == done.shape == (1, 4, 3)  # the start and the three waypoints
    assert np.allclose(own[0, :, 0], [0.5, 0.6, 0.7, 0.8]) and np.allclose(done[0, 1:, 1] - own[0, 1:, 1], 0.05)
