"""Sim-time timeout decorator and the executor's result on failure."""
import py_trees
from py_trees.common import Status

from runtime.executor import RunOptions, run_steps
from runtime.scenario import load_scenario
from skills.context import SimTimeout


class Forever(py_trees.behaviour.Behaviour):
    def update(self):
        return Status.RUNNING


def test_sim_timeout_uses_the_given_clock_not_wall_time():
    t = {"now": 0.0}
    node = SimTimeout("t", Forever("run"), duration_s=2.0, clock=lambda: t["now"])
    node.tick_once()
    assert node.status == Status.RUNNING
    t["now"] = 1.9
    node.tick_once()
    assert node.status == Status.RUNNING
    t["now"] = 2.0
    node.tick_once()
    assert node.status == Status.FAILURE
    assert "simulated time" in node.feedback_message
    assert node.decorated.status == Status.INVALID


def test_sim_timeout_passes_child_result():
    node = SimTimeout("t", py_trees.behaviours.Success("ok"), 1.0, clock=lambda: 0.0)
    node.tick_once()
    assert node.status == Status.SUCCESS


def test_task_time_limit_fails_the_running_step(root):
    scn = load_scenario(root / "scenarios" / "pickup_cup.yaml")
    scn.time_s = 1.5  # far too short for grasp + pickup
    r = run_steps(scn, scn.steps, RunOptions(seed=0, renderer="tiny", flow="keypoint"))
    assert r["success"] is False
    assert r["failure"]["step"] == 0 and r["failure"]["op"] == "grasp"
    assert "timed out" in r["failure"]["reason"] and "limits.time_s" in r["failure"]["reason"]
    assert [s["status"] for s in r["steps"]] == ["FAILURE", "NOT_RUN"]
    assert 1.5 <= r["sim_time_s"] <= 3.0
