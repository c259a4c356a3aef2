"""Recovery branches (scripted statuses, py-trees style), fault parsing, and a fault run."""
import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from bridgeact.runtime.scenario import ScenarioError, load_scenario, load_scenario_text
from bridgeact.spec import SceneObject, Step
from bridgeact.skills.behaviours import PredictFlow, flow_sanity, verify_with_resample
from bridgeact.skills.context import SkillContext
from bridgeact.skills.grasp_behaviours import GraspLost
from bridgeact.skills.registry import OPS
from bridgeact.skills.state import StepState
from bridgeact.skills.tree import build_tree


class FakeRobot:
    sim_time = 0.0

    def __init__(self, width=0.0):
        self.width, self.commands = width, []

    def gripper_width(self):
        return self.width

    def set_gripper(self, w):
        self.commands.append(w)


def _ctx(robot=None):
    objs = {"cup": SceneObject("cup", "cup", "red"), "plate": SceneObject("plate", "plate", "white")}
    return SkillContext(robot=robot or FakeRobot(), grounder=None, flow=None, objects=objs)


@pytest.fixture(autouse=True)
def clean_blackboard():
    py_trees.blackboard.Blackboard.clear()


def test_grasp_lost_gate():
    ctx = _ctx(FakeRobot(width=0.0))
    gate = GraspLost(ctx, StepState(1), "cup")
    gate.tick_once()
    assert gate.status == Status.SUCCESS and ctx.recoveries[1] and ctx.robot.commands == [0.08]
    ctx2 = _ctx(FakeRobot(width=0.05))
    gate2 = GraspLost(ctx2, StepState(1), "cup")
    gate2.tick_once()
    assert gate2.status == Status.FAILURE and 1 not in ctx2.recoveries


def test_held_ops_get_a_regrasp_branch_and_others_do_not():
    ctx = _ctx()
    root = build_tree(ctx, [Step("grasp", "cup"), Step("pickup", "cup"), Step("place", "plate", "cup")])
    grasp, pickup, place = [c for c in root.children if not getattr(c, "not_a_step", False)]
    assert isinstance(grasp, py_trees.composites.Sequence)
    for node in (pickup, place):
        assert isinstance(node, py_trees.composites.Selector)
        first, retry = node.children
        assert [c.name for c in retry.children][:2] == ["Grasp lost?", "0: grasp cup".replace("0", "1" if node is pickup else "2")]
        assert [c.name for c in retry.children][2] == first.name


def test_selector_runs_the_retry_only_after_the_first_branch_fails():
    first = py_trees.behaviours.StatusQueue("op", queue=[Status.RUNNING, Status.FAILURE], eventually=Status.FAILURE)
    gate = py_trees.behaviours.StatusQueue("grasp lost?", queue=[Status.SUCCESS], eventually=Status.SUCCESS)
    again = py_trees.behaviours.StatusQueue("op again", queue=[Status.RUNNING, Status.SUCCESS], eventually=Status.SUCCESS)
    root = py_trees.composites.Selector("step", memory=True, children=[
        first, py_trees.composites.Sequence("retry", memory=True, children=[gate, again])])
    statuses = []
    for _ in range(4):
        root.tick_once()
        statuses.append(root.status)
    assert statuses[:3] == [Status.RUNNING, Status.RUNNING, Status.SUCCESS]


def _flows():
    base = np.zeros((8, 4, 3)) + [0.5, 0.0, 0.05]
    good = base.copy()
    good[:, :, 2] += np.linspace(0, 0.15, 4)
    bad = base.copy()
    bad[:, :, 2] -= np.linspace(0, 0.3, 4)  # into the table
    return good, bad


@pytest.mark.parametrize("second_ok,expected", [(True, Status.SUCCESS), (False, Status.FAILURE)])
def test_verify_flow_resamples_once(second_ok, expected, monkeypatch):
    """Selector[Verify flow, Sequence[Resample flow, Verify resampled flow]]: the resample is a node of the
    tree, its recovery logged before it draws; the first check's FAILURE only decides the branch."""
    good, bad = _flows()
    ctx = _ctx()
    state = StepState(0, flow=bad, flow_rows=np.ones(8, bool))
    draws = []

    def predict(self):  # the resample draws the second flow
        draws.append(self.mode)
        state.flow = good if second_ok else bad
        return Status.SUCCESS

    monkeypatch.setattr(PredictFlow, "predict", predict)
    plugin = OPS.get("pickup")
    verify = verify_with_resample(ctx, state, plugin, Step("pickup", "cup"))
    verify.tick_once()
    assert verify.status == expected and draws == ["resample"]
    assert ctx.recoveries[0] == ["flow rejected (flow moves the manipulated points into the table); resampled"]
    first, (resample, again) = verify.children[0], verify.children[1].children
    assert first.status == Status.FAILURE and first.decides_branch and resample.status == Status.SUCCESS
    assert again.status == expected and not again.decides_branch
    if not second_ok:
        assert again.feedback_message.startswith("flow rejected twice")


def test_flow_sanity_reasons():
    good, bad = _flows()
    rows = np.ones(8, bool)
    pickup = OPS.get("pickup")
    assert flow_sanity(good, rows, pickup) is None
    assert "into the table" in flow_sanity(bad, rows, pickup)
    flat = np.repeat(good[:, :1], 4, axis=1)
    assert "does not go up" in flow_sanity(flat, rows, pickup)  # pickup's own check (`FlowOp.flow_check`)
    assert flow_sanity(flat, rows, OPS.get("push")) is None
    assert "non-finite" in flow_sanity(good * np.nan, rows, pickup)


BASE = ("version: 1\nname: f\nscene:\n  objects:\n    - {id: cup, type: cup, position: [0.5, 0, 0]}\n"
        "steps:\n  - {op: grasp, target: cup}\n")


@pytest.mark.parametrize("faults,key", [
    ("[{type: explode, at_s: 1}]", "faults[0].type"),
    ("[{type: drop}]", "faults[0].at_s"),
    ("[{type: occlude, what: mug}]", "faults[0].what"),
    ("[{type: perturb, what: cup, at_s: 1, offset: [1, 0, 0]}]", "faults[0].offset"),
    ("[{type: drop, at_s: 1, when: 2}]", "faults[0].when"),
    ("{type: drop}", "faults"),
])
def test_bad_faults_name_the_key(faults, key):
    with pytest.raises(ScenarioError) as e:
        load_scenario_text(BASE + f"faults: {faults}\n", "f.yaml")
    assert e.value.key == key


def test_faults_parse():
    s = load_scenario_text(BASE + "faults: [{type: depth_dropout, fraction: 0.3, from_s: 0, to_s: 2}]\n", "f.yaml")
    assert s.faults[0].type == "depth_dropout" and s.faults[0].args["fraction"] == 0.3


def test_dropped_cup_is_regrasped(root):
    from bridgeact.runtime.executor import RunOptions, run_steps

    scn = load_scenario(root / "scenarios/faults/pickup_cup_drop.yaml")
    r = run_steps(scn, scn.steps, RunOptions(seed=0, renderer="tiny", flow="keypoint"))
    assert r["faults"] and r["faults"][0]["type"] == "drop"
    assert r["steps"][1]["recoveries"] == 1 and "regrasp" in r["steps"][1]["recovery_log"][0]
    assert r["success"], r["failure"]


class HoldingRobot(FakeRobot):
    def __init__(self, width=0.02):
        super().__init__(width)
        self.holds = 0

    def hold(self):
        self.holds += 1


def test_a_finished_motion_reset_by_the_selector_does_not_stop_the_recovery():
    """A memory Selector clears its failed branch (stop → INVALID) on the tick after the recovery began
    moving: only a behaviour interrupted while RUNNING holds the arm."""
    from bridgeact.skills.behaviours import StepBehaviour

    class Move(StepBehaviour):
        moves_arm = True

        def __init__(self, ctx, statuses):
            super().__init__("move", ctx, StepState(0))
            self.statuses = list(statuses)

        def update(self):
            return self.statuses.pop(0)

    robot = HoldingRobot()
    done = Move(_ctx(robot), [Status.FAILURE])
    done.tick_once()
    done.stop(Status.INVALID)
    assert robot.holds == 0
    running = Move(_ctx(robot), [Status.RUNNING])
    running.tick_once()
    running.stop(Status.INVALID)
    assert robot.holds == 1
