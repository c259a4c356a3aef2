"""The rules planner, refusals, the registry and the API surface."""
from __future__ import annotations

import subprocess
import sys

import pytest

from bridgeact.agent.api import DEFAULT_PLANNER, PlanRefusal, UnknownPlanner, plan_instruction, planner_names
from bridgeact.agent.planners.demo import scene

OBJS = scene()


def plan(text: str) -> list[dict]:
    return [s.to_dict(phrases=False) for s in plan_instruction(text, OBJS, "rules")]


@pytest.mark.parametrize("text, ops", [
    ("Pour the water from the red cup into the bowl.", [("grasp", "red_cup", None), ("pour", "bowl", "red_cup")]),
    ("Please pick up the blue cup and then put it on the plate",
     [("grasp", "blue_cup", None), ("pickup", "blue_cup", None), ("place", "plate", "blue_cup")]),
    ("Take the knife and cut the apple with it", [("grasp", "knife", None), ("cut", "apple", "knife")]),
    ("Open the oven, then close it", [("grasp", "oven", None), ("open", "oven", None),
                                      ("grasp", "oven", None), ("close", "oven", None)]),
    ("push the button", [("press", "button", None)]),
    ("hang the mug up", [("grasp", "mug", None), ("hang_on", "hook", "mug")]),
    ("slide the drawer open", [("grasp", "drawer", None), ("open", "drawer", None)]),
])
def test_rules_plans(text, ops):
    assert [(s["op"], s["target"], s.get("tool")) for s in plan(text)] == ops


def test_params():
    assert plan("push the block 20 cm to the left") == [
        {"op": "push", "target": "block", "params": {"distance_m": 0.2, "direction": "left"}}]


@pytest.mark.parametrize("text, words", [
    ("pick up the green cup", "no green cup"),
    ("put the cup in the bowl", "ambiguous"),
    ("throw the apple", "no skill does `throw`"),
    ("cut the bowl", "`cut` needs"),
    ("fold the towel", "no `towel`"),
    ("press the blue button", "no blue button"),
    ("push the block 3 m to the left", "distance_m"),
    ("", "empty"),
])
def test_refusals(text, words):
    with pytest.raises(PlanRefusal) as e:
        plan_instruction(text, OBJS, "rules")
    assert words in e.value.reason


def test_unknown_planner():
    with pytest.raises(UnknownPlanner) as e:
        plan_instruction("press the button", OBJS, "gpt-17")
    assert isinstance(e.value, KeyError) and "gpt-17" in str(e.value) and "rules" in str(e.value)
    with pytest.raises(UnknownPlanner):
        plan_instruction("press the button", OBJS, "hf:")


def test_names_and_default():
    names = planner_names()
    assert "rules" in names and DEFAULT_PLANNER in names
    assert any(n.startswith("hf:") for n in names) and any(n.startswith("openai:") for n in names)


def test_api_import_is_light():
    code = "import sys, agent.api; assert 'torch' not in sys.modules and 'transformers' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_an_id_that_is_also_a_type_word_defers_to_the_colour():
    """"the red mug" where `mug` is the pink one and `mug_2` the red one names `mug_2`, not a refusal."""
    from bridgeact.spec import ObjectSpec

    objs = [ObjectSpec("mug", "mug", (0.5, 0.0, 0.0), (0.95, 0.5, 0.7), "pink"),
            ObjectSpec("mug_2", "mug", (0.6, 0.2, 0.0), (0.79, 0.26, 0.12), "red"),
            ObjectSpec("plate", "plate", (0.4, -0.2, 0.0), (0.5, 0.5, 0.5), "gray")]
    steps = plan_instruction("put the red mug on the gray plate", objs, "rules")
    assert [(s.op, s.target, s.tool) for s in steps] == [("grasp", "mug_2", None), ("place", "plate", "mug_2")]
    with pytest.raises(PlanRefusal, match="green mug"):
        plan_instruction("put the green mug on the plate", objs, "rules")
