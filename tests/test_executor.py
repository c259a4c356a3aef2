"""Sim-time timeout decorator and the executor's result on failure."""
import py_trees
from py_trees.common import Status

from bridgeact.runtime.executor import RunOptions, run_steps
from bridgeact.runtime.scenario import load_scenario
from bridgeact.skills.context import SimTimeout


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


def test_ctrl_c_is_taken_between_ticks():
    """The first SIGINT only sets a flag the tick loop reads (a KeyboardInterrupt raised inside a finaliser
    would be swallowed); the second raises at once; restore() puts the previous handler back."""
    import os
    import signal

    import pytest

    from bridgeact.runtime.executor import _CtrlC

    before = signal.getsignal(signal.SIGINT)
    c = _CtrlC()
    c.install()
    try:
        os.kill(os.getpid(), signal.SIGINT)
        assert c.requested
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
    finally:
        c.restore()
    assert signal.getsignal(signal.SIGINT) is before


def test_runtime_flow_predicts_on_one_thread(tmp_path):
    """A run's learned flow predicts on one torch thread (its results do not depend on the core count);
    other predictors are left as they are."""
    from bridgeact.flow.config import preset
    from bridgeact.flow.model.checkpoint import save_checkpoint
    from bridgeact.flow.model.network import FlowNet
    from bridgeact.runtime.executor import runtime_flow

    cfg = preset("tiny")
    path = save_checkpoint(str(tmp_path / "t.safetensors"), FlowNet(cfg.model), cfg)
    assert runtime_flow(path).num_threads == 1
    assert getattr(runtime_flow("keypoint"), "num_threads", None) is None


def test_cli_and_run_options_share_their_defaults():
    """`bridgeact run` / `regress` with no flags run what RunOptions() runs (one table: RUN_DEFAULTS)."""
    import dataclasses

    from bridgeact.runtime.cli import build_parser
    from bridgeact.runtime.executor import RunOptions
    from bridgeact.spec import RUN_DEFAULTS

    opts = {f.name: f.default for f in dataclasses.fields(RunOptions)}
    run = vars(build_parser().parse_args(["run", "x.yaml"]))
    regress = vars(build_parser().parse_args(["regress", "x.yaml"]))
    for key, value in RUN_DEFAULTS.items():
        assert opts[key] == run[key] == value
        if key != "renderer":
            assert regress[key] == value


def test_a_crash_while_finishing_the_run_is_its_failure_not_the_suites(monkeypatch):
    """An exception while the run settles or is judged (after the tick loop) still gives the run's result,
    failed with the reason, so a regress suite goes on to the next run."""
    from bridgeact.runtime import executor
    from tests.conftest import ROOT

    def boom(*args):
        raise RuntimeError("boom")

    monkeypatch.setattr(executor, "_finish", boom)
    scn = load_scenario(ROOT / "scenarios/press_button.yaml")
    r = run_steps(scn, scn.steps, RunOptions(seed=0, policy="scripted"))
    assert r["success"] is False and r["wall_time_s"] > 0
    assert r["failure"]["reason"] == "internal error while finishing the run: RuntimeError: boom"
