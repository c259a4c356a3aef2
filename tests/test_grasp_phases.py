"""ExecuteGrasp's per-phase sim-time limits (fake robot), its approach from above the scene, and
the bottom-hinged door's top edge seen about the hinge (bridgeact.geometry.articulation.door_top_edge)."""
import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from bridgeact.geometry.articulation import Hinge, door_top_edge
from bridgeact.spec import SceneObject
from bridgeact.skills.context import SkillContext
from bridgeact.skills.grasp import GraspCandidate
from bridgeact.skills.approach import approach_legs, phase_limit_s
from bridgeact.skills.grasp_behaviours import ExecuteGrasp
from bridgeact.skills.state import StepState


class StuckRobot:
    """A robot whose moves never finish (an open door in the way)."""

    def __init__(self):
        self.sim_time, self.moves, self.T = 0.0, [], np.eye(4)
        self.T[:3, 3] = [0.3, 0.0, 0.2]

    def commanded_tcp(self):
        return self.T.copy()

    def tcp(self):
        return self.T.copy()

    def move_to(self, T, speed=1.0, check=True):
        self.moves.append(T.copy())

    def motion_done(self, tol_m=0.004):
        return False

    def reachable(self, T):
        return True

    def set_gripper(self, w):
        pass

    def gripper_width(self):
        return 0.05

    def hold(self):
        pass


@pytest.fixture(autouse=True)
def clean_blackboard():
    py_trees.blackboard.Blackboard.clear()


def _grasp(x):
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [x, 0.0, 0.1]
    return GraspCandidate(T, 0.02, 1.0, 0.0)


def test_blocked_phase_regrasps_once_then_fails_naming_the_phase():
    robot = StuckRobot()
    ctx = SkillContext(robot=robot, grounder=None, flow=None, objects={"cup": SceneObject("cup", "cup", "red")})
    b = ExecuteGrasp(ctx, StepState(0, grasps=[_grasp(0.5), _grasp(0.55)]), "cup")
    status = Status.RUNNING
    for _ in range(400):
        robot.sim_time += 0.1
        b.tick_once()
        status = b.status
        if status != Status.RUNNING:
            break
    assert status == Status.FAILURE
    assert ctx.recoveries[0] and "not reached" in ctx.recoveries[0][0]  # the first block → regrasp
    assert b.feedback_message.startswith("retreat") or "not reached" in b.feedback_message
    assert robot.sim_time < 40.0  # never the scenario's limit


def test_approach_comes_down_from_above_the_scene():
    here, pre, T = np.eye(4), np.eye(4), np.eye(4)
    here[:3, 3], pre[:3, 3], T[:3, 3] = [0.3, 0.0, 0.2], [0.6, 0.2, 0.25], [0.7, 0.2, 0.25]
    legs = approach_legs(here, pre, T, top=0.45)
    assert [n for n, *_ in legs] == ["lift", "above", "pregrasp", "approach"]
    assert legs[0][1][2, 3] == pytest.approx(0.45) and legs[1][1][:2, 3] == pytest.approx(pre[:2, 3])
    assert [n for n, *_ in approach_legs(here, pre, T, top=0.1)] == ["pregrasp", "approach"]
    assert phase_limit_s(0.35, 1.0, 0.35) == pytest.approx(5.0)


def test_door_top_edge_of_a_tilted_bottom_hinged_door():
    tilt = np.radians(50.0)
    u = np.array([-np.sin(tilt), 0.0, np.cos(tilt)])  # hinge at x=0.6, door folds toward the robot (−x)
    s = np.linspace(0.0, 0.3, 60)
    y = np.linspace(-0.15, 0.15, 30)
    pts = np.array([[0.6, 0.0, 0.05] + u * a + [0.0, b, 0.0] for a in s for b in y])
    hinge = Hinge(np.array([0.6, 0.0, 0.05]), np.array([0.0, -1.0, 0.0]), np.array([-1.0, 0, 0]), "bottom", 0.25)
    handle = np.array([0.6, 0.0, 0.05]) + u * 0.25 + np.array([-np.cos(tilt), 0, -np.sin(tilt)]) * 0.05
    seen = door_top_edge(pts, hinge, handle)
    assert seen is not None
    d, edge, angle = seen
    assert edge == pytest.approx(0.3, abs=0.01) and np.degrees(angle) == pytest.approx(50.0, abs=2.0)
