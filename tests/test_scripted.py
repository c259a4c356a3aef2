"""Scripted demonstrator (`--policy scripted`): op scripts on both embodiments, CLI wiring."""
from __future__ import annotations

from pathlib import Path

import pytest

from bridgeact.agent.plan import canonicalize
from bridgeact.runtime.executor import RunOptions, run_steps
from bridgeact.runtime.scenario import load_scenario

SCN = Path(__file__).resolve().parents[1] / "scenarios"


def _run(name: str, embodiment: str, seed: int = 1):
    scn = load_scenario(SCN / f"{name}.yaml")
    steps = canonicalize(scn.steps, scn.objects)
    return run_steps(scn, steps, RunOptions(seed=seed, policy="scripted", embodiment=embodiment, renderer="tiny"))


@pytest.mark.parametrize("name,embodiment", [
    ("press_button", "franka"), ("open_drawer", "franka"), ("pickup_mug", "franka"),
    ("hang_mug", "hand"), ("cut_fruit", "hand"), ("open_oven", "hand"), ("push_block", "hand"),
])
def test_scripted_op_succeeds(name, embodiment):
    r = _run(name, embodiment)
    assert r["success"], (r["failure"], r["predicates"])
    assert r["options"]["policy"] == "scripted"
    assert all(s["status"] == "SUCCESS" for s in r["steps"])


def test_hand_embodiment_replaces_the_arm():
    from bridgeact.runtime.hand import FloatingHand
    from bridgeact.runtime.scripted import build_scripted_tree
    from bridgeact.runtime.world import World

    scn = load_scenario(SCN / "press_button.yaml")
    w = World(scn, renderer="tiny")
    try:
        class Ctx:  # only `robot` is read
            from bridgeact.runtime.interface import RobotInterface
            robot = RobotInterface(w)

        tree = build_scripted_tree(Ctx, canonicalize(scn.steps, scn.objects), w, embodiment="hand")
        assert isinstance(w.robot, FloatingHand) and w.hand is w.robot
        assert "hand" in w.labels.values() and "robot" not in w.labels.values()
        assert [c.name.split(":")[1].split()[0] for c in tree.children] == ["press"]
    finally:
        w.close()


def test_cli_embodiment_needs_the_scripted_policy(capsys):
    from bridgeact.runtime.cli import main

    assert main(["run", str(SCN / "press_button.yaml"), "--embodiment", "hand", "--renderer", "tiny"]) == 2
    assert "--policy scripted" in capsys.readouterr().err
    assert main(["run", str(SCN / "press_button.yaml"), "--policy", "scripted", "--embodiment", "hand",
                 "--renderer", "tiny"]) == 0


@pytest.mark.parametrize("op,role,what", [("place", "target", "drawer"), ("pickup", "target", "basket")])
def test_scripted_on_a_generated_scene(op, role, what):
    """The first generated train scene (seed 0) whose step puts `what` in `role`: placing into an open
    drawer, picking up a basket."""
    from bridgeact.runtime.generate.generator import generate
    from bridgeact.runtime.scenario import load_scenario_text

    for g in generate([op], 20, 0, "train"):
        scn = load_scenario_text(g.text, g.file)
        if scn.object(getattr(scn.steps[0], role)).type == what:
            break
    else:
        pytest.fail(f"no {op} scene with a {what} as {role} in the first 20")
    r = run_steps(scn, canonicalize(scn.steps, scn.objects), RunOptions(seed=0, policy="scripted", renderer="tiny"))
    assert r["success"], (g.file, r["failure"], r["predicates"])
