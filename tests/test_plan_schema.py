"""Plan schema validation and canonicalisation (docs/contracts.md §2)."""
from __future__ import annotations

import pytest

from bridgeact.agent.plan import PlanError, PlanRefusal, canonicalize, plan_to_dict, validate_steps
from bridgeact.agent.planners.demo import scene

OBJS = scene()


def canon(raw):
    return [s.to_dict() for s in canonicalize(validate_steps(raw, OBJS), OBJS)]


def test_pour_gets_grasp_of_tool():
    assert canon([{"op": "pour", "tool": "red_cup", "target": "bowl"}]) == [
        {"op": "grasp", "target": "red_cup"}, {"op": "pour", "target": "bowl", "tool": "red_cup"}]


def test_open_gets_handle_grasp_and_redundant_grasp_dropped():
    assert canon([{"op": "open", "target": "oven"}]) == [
        {"op": "grasp", "target": "oven", "region": "handle"}, {"op": "open", "target": "oven"}]
    assert canon([{"op": "grasp", "target": "red_cup"}, {"op": "grasp", "target": "red_cup"},
                  {"op": "pickup", "target": "red_cup"}]) == [
        {"op": "grasp", "target": "red_cup"}, {"op": "pickup", "target": "red_cup"}]


def test_release_then_regrasp():
    out = canon([{"op": "place", "tool": "red_cup", "target": "plate"},
                 {"op": "pickup", "target": "red_cup"}])
    assert [s["op"] for s in out] == ["grasp", "place", "grasp", "pickup"]


def test_alias_and_params():
    out = canon([{"op": "hang-on", "tool": "mug", "target": "hook"},
                 {"op": "push", "target": "block", "params": {"distance_m": 0.2, "direction": "left"}}])
    assert out[1]["op"] == "hang_on" and out[2]["params"] == {"distance_m": 0.2, "direction": "left"}


@pytest.mark.parametrize("raw, key", [
    ([], "steps"),
    ([{"op": "fly", "target": "bowl"}], "steps[0].op"),
    ([{"op": "grasp", "target": "sink"}], "steps[0].target"),
    ([{"op": "pour", "target": "bowl"}], "steps[0].tool"),
    ([{"op": "pour", "tool": "apple", "target": "bowl"}], "steps[0].tool"),
    ([{"op": "open", "target": "red_cup"}], "steps[0].target"),
    ([{"op": "press", "target": "button", "tool": "knife"}], "steps[0].tool"),
    ([{"op": "push", "target": "block", "params": {"distance_m": 3}}], "steps[0].params.distance_m"),
    ([{"op": "push", "target": "block", "speed": 1}], "steps[0].speed"),
])
def test_errors_name_the_key(raw, key):
    with pytest.raises(PlanError) as e:
        validate_steps(raw, OBJS)
    assert e.value.key == key and f"`{key}`" in str(e.value)


def test_refusal_is_plan_error_with_reason():
    e = PlanRefusal("the scene has no sink.")
    assert isinstance(e, PlanError) and isinstance(e, ValueError) and e.reason == "the scene has no sink."


def test_plan_to_dict():
    steps = validate_steps([{"op": "press", "target": "button"}], OBJS)
    assert plan_to_dict(steps, "press it") == {"instruction": "press it",
                                               "steps": [{"op": "press", "target": "button"}]}


def test_param_overrides_are_checked_like_a_plans_step_parameters():
    """`--param OP.NAME=VALUE` (run, do, regress, and `--also param=…`): set on every step of that op."""
    from bridgeact.agent.plan import format_param_overrides, parse_param_overrides, with_params
    from bridgeact.runtime.regress import parse_variant
    from bridgeact.spec import Step

    over = parse_param_overrides(["cut.aim=flow", "hang-on.heading=flow", "pickup.height_m=0.2"])
    assert over == {"cut": {"aim": "flow"}, "hang_on": {"heading": "flow"}, "pickup": {"height_m": 0.2}}
    assert format_param_overrides(over) == ["cut.aim=flow", "hang_on.heading=flow", "pickup.height_m=0.2"]
    steps = with_params([Step("grasp", "knife"), Step("cut", "apple", "knife")], over)
    assert steps[0].params == {} and steps[1].params == {"aim": "flow"}
    for bad, says in (("cut.aim=sideways", "one of target, flow"), ("cut.depth=1", "not a parameter of `cut`"),
                      ("slice.aim=flow", "not a known operation"), ("cut=flow", "OP.NAME=VALUE"),
                      ("pickup.height_m=high", "finite number"), ("pickup.height_m=9", r"in \[0.03, 0.4\]")):
        with pytest.raises(PlanError, match=says) as e:
            parse_param_overrides([bad])
        assert e.value.key == f"--param {bad}"
    base = {"policy": "affordance", "grounder": "rgbd", "flow": "diffusion", "embodiment": "franka",
            "param": "cut.aim=flow"}
    v = parse_variant("param=cut.aim=target,param=hang_on.aim=flow,flow=keypoint", base)
    assert v["param"] == "cut.aim=target,hang_on.aim=flow" and v["flow"] == "keypoint"
