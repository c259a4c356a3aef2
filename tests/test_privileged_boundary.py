"""The default policy sees only the camera, its own joints and the plan — enforced.

Each of the ten ops (scenarios/suites/ten_ops.txt, seed 0) runs with the default policy inside
`privileged_guard.Boundary`, which raises on any privileged query made from the policy's side (non-robot
poses, AABBs, joint states, contacts, segmentation, labels; tests/privileged_guard.py says what it wraps).
The ten run with the keypoint flow (the same skills, faster); two of them also with the default
(diffusion) flow. A guard that could not fail would prove nothing: the first tests show it raising.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bridgeact.runtime.executor import RunOptions, run_steps
from bridgeact.runtime.regress import collect
from bridgeact.runtime.scenario import load_scenario
from bridgeact.spec import RUN_DEFAULTS, SceneObject
from tests.privileged_guard import Boundary, PrivilegedAccess

ROOT = Path(__file__).resolve().parents[1]
TEN_OPS = [p.stem for p in collect([str(ROOT / "scenarios" / "suites" / "ten_ops.txt")])]


@pytest.fixture
def boundary(monkeypatch, root):
    monkeypatch.chdir(root)
    return Boundary().install(monkeypatch)


def _run(name: str, flow: str) -> dict:
    from bridgeact.runtime.cli_commands import resolve_steps

    scn = load_scenario(f"scenarios/{name}.yaml")
    return run_steps(scn, resolve_steps(scn, None), RunOptions(seed=0, flow=flow))


def test_the_suite_is_the_ten_ops():
    assert len(TEN_OPS) == 10 and len(set(TEN_OPS)) == 10


def test_the_guard_raises_on_each_kind_of_privileged_query(boundary, root):
    """Armed, it refuses an object's pose (World and pybullet), AABB, contacts, joint state, a camera render
    and the labels, and lets the robot read its own joints and take a camera frame without segmentation."""
    from bridgeact.runtime._pb import p
    from bridgeact.runtime.interface import RobotInterface, Segmentation
    from bridgeact.runtime.world import World

    w = World(load_scenario(root / "scenarios" / "open_drawer.yaml"))
    try:
        seg = Segmentation()
        robot = RobotInterface(w, None, seg)
        drawer = w.objects["drawer"].body
        queries = {
            "World.object_pose": lambda: w.object_pose("drawer"),
            "World.object_aabb": lambda: w.object_aabb("drawer"),
            "World.contacts": lambda: w.contacts("drawer", w.robot.body),
            "World.observe": lambda: w.observe(),
            "World.labels": lambda: w.labels,
            "pybullet.getBasePositionAndOrientation": lambda: p.getBasePositionAndOrientation(drawer, physicsClientId=w.cid),
            "pybullet.getJointState": lambda: p.getJointState(drawer, 0, physicsClientId=w.cid),
            "pybullet.getContactPoints": lambda: p.getContactPoints(w.robot.body, physicsClientId=w.cid),
            "pybullet.getAABB": lambda: p.getAABB(w.robot.body, -1, physicsClientId=w.cid),
        }
        with boundary.policy_side():
            obs = robot.observe()
            assert obs.seg is None and obs.labels is None and obs.self_mask is not None and obs.self_mask.any()
            robot.joints(), robot.tcp(), robot.gripper_width()
            for what, query in queries.items():
                with pytest.raises(PrivilegedAccess, match=what.replace(".", r"\.")):
                    query()
            with pytest.raises(PrivilegedAccess, match="the segmentation channel"):
                seg(obs)
        assert len(boundary.violations) == len(queries) + 1
        assert seg(obs)[0].shape == obs.depth.shape  # disarmed: the world's side reads it
        assert boundary.checked["robot_calls"] > 0
    finally:
        w.close()


def test_the_self_mask_is_the_robots_model_not_the_segmentation(root):
    """The self-filter (the arm's model at its measured joints) marks the robot's pixels the simulator's
    segmentation labels `robot` — on the depth that is valid — with no segmentation read."""
    from bridgeact.runtime.world import World

    w = World(load_scenario(root / "scenarios" / "hang_mug.yaml"))
    try:
        frame = w.observe()
        robot_ids = [v for v, name in frame.labels.items() if name == "robot"]
        valid = np.isfinite(frame.depth) & (frame.depth > 0)
        truth = np.isin(frame.seg, robot_ids) & valid
        assert truth.sum() > 1000
        assert np.array_equal(frame.self_mask & valid, truth)
    finally:
        w.close()


def test_skills_are_told_only_id_type_and_colour(boundary):
    """The context's objects are SceneObjects (id, type, colour word); an ObjectSpec is refused."""
    from bridgeact.skills.context import SkillContext

    scn = load_scenario("scenarios/pickup_cup.yaml")
    cup = next(o for o in scn.objects if o.id == "cup")
    assert cup.scene_object() == SceneObject("cup", "cup", cup.color_name)
    with pytest.raises(ValueError, match="SceneObject"):
        SkillContext(robot=None, grounder=None, flow=None, objects={"cup": cup})


@pytest.mark.parametrize("name", TEN_OPS)
def test_each_op_runs_with_no_privileged_read(boundary, name):
    r = _run(name, "keypoint")
    assert boundary.violations == [], boundary.violations
    assert r["success"], r["failure"]  # the whole plan ran under the guard
    assert boundary.checked["ticks"] > 10 and boundary.checked["observations"] > 0


@pytest.mark.parametrize("name", ["place_cup_on_plate", "hang_mug"])
def test_the_default_flow_runs_with_no_privileged_read(boundary, name):
    assert RUN_DEFAULTS["policy"] == "affordance"
    r = _run(name, RUN_DEFAULTS["flow"])
    assert boundary.violations == [], boundary.violations
    assert r["success"], r["failure"]
