"""Grounding the object in the hand: hidden by the fingers or looking like another object, its region is
the hand's model of it at the TCP (fake robot and grounder, no simulator)."""
import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from bridgeact.grounding.base import GroundingError, Observation
from bridgeact.skills.behaviours import Ground
from bridgeact.skills.context import SkillContext
from bridgeact.skills.state import StepState
from bridgeact.spec import SceneObject


class Robot:
    sim_time = 1.0

    def observe(self):
        return Observation(np.zeros((4, 6, 3)), np.ones((4, 6)), np.eye(3), np.eye(4))

    def tcp(self):
        T = np.eye(4)
        T[:3, 3] = [0.5, 0.1, 0.2]
        return T


class Hidden:  # the grounder does not find it
    def ground(self, obs, oid, text, part=None):
        raise GroundingError(f"`{text}` not visible")


@pytest.fixture(autouse=True)
def clean_blackboard():
    py_trees.blackboard.Blackboard.clear()


def _ground(held: str | None, model):
    ctx = SkillContext(robot=Robot(), grounder=Hidden(), flow=None, objects={"cup": SceneObject("cup", "cup", "red")})
    bb = py_trees.blackboard.Client(name="test")
    for k in ("/held", "/held_model"):
        bb.register_key(key=k, access=py_trees.common.Access.WRITE)
    bb.set("/held", held)
    bb.set("/held_model", model)
    state = StepState(1)
    node = Ground(ctx, state, "tool", "cup")
    node.setup()
    node.initialise()
    return node, state


def test_a_held_object_the_camera_misses_is_the_hands_model_at_the_tcp():
    node, state = _ground("cup", ("cup", np.array([[0.0, 0.0, 0.05], [0.01, 0.0, 0.06]])))
    assert node.update() == Status.SUCCESS
    assert state.tool_region.points == pytest.approx(np.array([[0.5, 0.1, 0.25], [0.51, 0.1, 0.26]]))
    assert state.tool_region.mask.shape == (4, 6) and state.tool_region.info["held_model"]


def test_without_a_model_a_missed_object_still_fails():
    node, state = _ground("cup", None)
    assert node.update() == Status.RUNNING  # looks again once
    assert node.update() == Status.FAILURE and state.tool_region is None
