"""The tree shows what happens: a closed-loop re-prediction is nodes of the tree, seen as status changes on the
tick it is made (fake robot, grounder and flow; the toy op `raise` of tests/toy_op.py)."""
from __future__ import annotations

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from bridgeact.grounding.base import Region
from bridgeact.skills.context import SkillContext
from bridgeact.skills.registry import OPS
from bridgeact.skills.state import StepState
from bridgeact.spec import SceneObject, Step


class Robot:
    """Arrives at once; holds the cup (its gripper is 4 cm open on it)."""

    def __init__(self):
        self.T, self.sim_time, self.held = np.eye(4), 0.0, 0
        self.T[:3, 3] = [0.5, 0.0, 0.1]

    def tcp(self):
        return self.T.copy()

    commanded_tcp = tcp

    def move_to(self, T, speed=1.0, check=True):
        self.T = np.asarray(T, float).copy()

    def motion_done(self, tol_m=0.004):
        return True

    def reachable_chain(self, Ts):
        return True

    def gripper_width(self):
        return 0.04

    def gripper_points(self, n=32):
        return self.T[:3, 3] + np.random.default_rng(0).normal(scale=0.005, size=(n, 3))

    def observe(self):
        return Obs()

    def hold(self):
        self.held += 1

    def set_gripper(self, w):
        pass


class Obs:
    def scene_cloud(self, n, **kw):
        return np.zeros((n, 6), np.float32)


class Grounder:
    def __init__(self, robot):
        self.robot, self.calls = robot, 0

    def ground(self, obs, oid, text, part=None):
        self.calls += 1
        pts = self.robot.T[:3, 3] - [0, 0, 0.05] + np.random.default_rng(1).normal(scale=0.01, size=(40, 3))
        return Region(oid, part, pts.astype(np.float32), np.zeros((40, 3)), np.zeros((2, 2), bool))


class UpFlow:
    """Each prediction: every query 1 cm up per frame (3 cm over the horizon), with sideways drift."""

    horizon, closed_loop_replans = 4, 10

    def __init__(self):
        self.seeds = []

    def predict(self, q, seed=0):
        self.seeds.append(seed)
        steps = np.array([[0.002 * t, 0.0, 0.01 * t] for t in range(4)])
        return (q.queries[:, None, :] + steps[None]).astype(np.float32)  # (Nq, T, 3)


def _raise_tree(robot: Robot, params: dict, seed: int = 0):
    """The toy op's subtree on the fakes, the cup held (a clean blackboard) → (tree, ctx)."""
    py_trees.blackboard.Blackboard.clear()
    ctx = SkillContext(robot=robot, grounder=Grounder(robot), flow=UpFlow(),
                       objects={"cup": SceneObject("cup", "cup", "red")}, seed=seed)
    bb = py_trees.blackboard.Client(name="test")
    bb.register_key(key="/held", access=py_trees.common.Access.WRITE)
    bb.set("/held", "cup")
    return OPS.get("raise").subtree(ctx, StepState(0), Step("raise", "cup", params=params), []), ctx


@pytest.fixture
def run(toy):
    robot = Robot()
    tree, ctx = _raise_tree(robot, {"height_m": 0.08}, seed=3)
    watch = ("Post-condition holds?", "Progress", "Re-ground target: cup", "Re-predict flow", "Follow waypoints")
    nodes = {n.name: n for n in tree.iterate() if n.name in watch}
    ticks = []
    for _ in range(30):
        tree.tick_once()
        robot.sim_time += 0.05
        ticks.append({name: n.status for name, n in nodes.items()})
        ticks[-1]["text"] = py_trees.display.unicode_tree(tree, show_status=True)
        if tree.status != Status.RUNNING:
            break
    return tree, ctx, ticks, nodes


def test_each_replan_is_a_pulse_of_node_statuses_on_its_tick(run):
    tree, ctx, ticks, nodes = run
    assert tree.status == Status.SUCCESS
    replans = [k for k, t in enumerate(ticks) if t["Re-predict flow"] == Status.SUCCESS]
    # 8 cm needs 7.2: 3 cm per prediction → the third; its two re-plans on the ticks their last waypoint ended
    assert replans == [3, 6]
    for k in replans:
        t = ticks[k]
        assert t["Post-condition holds?"] == Status.FAILURE and t["Progress"] == Status.SUCCESS
        assert t["Re-ground target: cup"] == Status.SUCCESS and t["Follow waypoints"] == Status.RUNNING
        assert "Re-predict flow" in t["text"] and "prediction" in t["text"]
        nxt = ticks[k + 1]  # the next tick clears the re-plan's nodes while the new waypoints are followed
        assert all(nxt[n] == Status.INVALID for n in ("Post-condition holds?", "Progress", "Re-predict flow"))
    assert ticks[-1]["Post-condition holds?"] == Status.SUCCESS
    assert nodes["Post-condition holds?"].feedback_message == "done after 3 prediction(s)"


def test_the_loop_judges_and_replans_within_the_tick_with_its_seeds_and_events(run):
    tree, ctx, ticks, nodes = run
    assert ctx.flow.seeds == [3 + 0, 3 + 10, 3 + 20]  # the first prediction, then seed offset 10·k
    flows = [e["text"] for e in ctx.events if e["text"].startswith("flow ")]
    assert [f.split(":")[0] for f in flows] == ["flow 1", "flow 2", "flow 3"]
    assert all("turn 0°" in f for f in flows)  # the constraint kept only the height
    assert ctx.grounder.calls == 3  # the step's grounding and one re-grounding per re-plan


def test_a_stalled_loop_fails_at_progress_with_the_reason(toy):
    """The hand stops rising: Progress fails after the stall window; the judge's FAILURE is a branch, not the reason."""
    class Stuck(Robot):
        def move_to(self, T, speed=1.0, check=True):
            pass  # blocked

    robot = Stuck()
    tree, ctx = _raise_tree(robot, {})
    for _ in range(60):
        tree.tick_once()
        robot.sim_time += 0.05
        if tree.status != Status.RUNNING:
            break
    from bridgeact.runtime.executor import _failure_reason

    assert tree.status == Status.FAILURE
    reason = _failure_reason(tree)
    assert reason.startswith("progress stalled (the last 3 predictions") and "hand rose 0.0 cm" in reason
    assert any(e["text"].startswith("Execute flow: progress stalled") for e in ctx.events)


def test_the_rerun_trace_logs_each_replan_on_its_tick(toy, tmp_path):
    """runtime/trace.py logs a TextLog on every node's status change: each re-prediction is one."""
    from bridgeact.runtime.trace import Tracer

    robot = Robot()
    tree, ctx = _raise_tree(robot, {"height_m": 0.08})
    tr = Tracer(str(tmp_path / "t.rrd"), run_name="closed_loop")

    class TextLogs:  # the tracer's rerun module, its TextLogs kept here instead of written
        def __init__(self, rr):
            self.rr = rr

        def __getattr__(self, k):
            return getattr(self.rr, k)

        def TextLog(self, text, level="INFO"):
            return ("TextLog", text)

    logs: list[tuple[int, str, str]] = []
    real_log = tr._rec.log

    def log(entity, obj, *a, **k):
        if isinstance(obj, tuple):
            logs.append((tr.tick, entity, obj[1]))
            return None
        return real_log(entity, obj, *a, **k)

    tr._rr, tr._rec.log = TextLogs(tr._rr), log
    for k in range(30):
        tr.set_time(k, robot.sim_time)
        tree.tick_once()
        tr.log_tree(tree)
        robot.sim_time += 0.05
        if tree.status != Status.RUNNING:
            break
    tr.close()
    repredict = [(t, text) for t, e, text in logs if e.endswith("Re-predict_flow")]
    assert repredict == [(3, "INVALID → SUCCESS: prediction 2"), (4, "SUCCESS → INVALID: prediction 2"),
                         (6, "INVALID → SUCCESS: prediction 3"), (7, "SUCCESS → INVALID: prediction 3")]
    judged = [text for t, e, text in logs if e.endswith("Post-condition_holds") and text.startswith("INVALID → ")]
    assert judged == ["INVALID → FAILURE: not yet: hand rose 3.0 cm, need 7.2 cm",
                      "INVALID → FAILURE: not yet: hand rose 6.0 cm, need 7.2 cm",
                      "INVALID → SUCCESS: done after 3 prediction(s)"]
