"""runtime.scenario: YAML loading, validation messages, seeded randomisation (offline, fast)."""
from __future__ import annotations

import copy
import math
import pickle
from pathlib import Path
from typing import Any

import pytest
import yaml

from bridgeact.runtime.scenario import (
    MAX_BYTES, OVERLAP_TOL_M, ScenarioError, apply_randomization, load_scenario, load_scenario_text,
    overlap_m, parse_scenario, reach_problem,
)
from bridgeact.spec import NAMED_COLORS, TYPE_SIZES, footprint_radius

FULL = """\
version: 1
name: pour_water
description: Pour the water from the red cup into the bowl.
seed: 4
scene:
  camera:
    position: [1.1, 0.0, 0.7]
    look_at: [0.5, 0.0, 0.05]
    width: 640
    height: 480
    fov_deg: 58
    depth_noise_m: 0.001
  objects:
    - id: cup
      type: cup
      color: red
      position: [0.50, -0.12, 0.0]
      yaw_deg: 0
      size: {radius: 0.035, height: 0.09}
      contents: {particles: 40}
    - id: bowl
      type: bowl
      position: [0.55, 0.15, 0.0]
    - id: oven
      type: oven
      position: [0.85, 0.0, 0.0]
      joint: {start: 0.25}
    - id: apple
      type: fruit
      color: [0.2, 0.8, 0.1]
      position: [0.40, 0.28, 0.0]
  randomize:
    position_jitter_m: 0.03
    yaw_jitter_deg: 20
instruction: Pour the water from the red cup into the bowl.
steps:
  - {op: grasp, target: cup}
  - {op: pour, tool: cup, target: bowl}
success:
  - {predicate: fraction_inside, what: cup.contents, container: bowl, at_least: 0.6}
  - {predicate: upright, what: bowl, max_tilt_deg: 30}
  - {predicate: moved, what: bowl, direction: [1, 0, 0], min_distance_m: 0.01}
  - {predicate: joint_fraction, what: oven, at_most: 0.3}
limits:
  time_s: 60
"""
BASE: dict[str, Any] = yaml.safe_load(FULL)
DEL = object()


def mutated(*edits: tuple[str, Any]) -> dict[str, Any]:
    """Copy of BASE with `a.b.0.c` paths set (DEL removes the key)."""
    d = copy.deepcopy(BASE)
    for path, value in edits:
        parts = [int(p) if p.isdigit() else p for p in path.split(".")]
        node: Any = d
        for p in parts[:-1]:
            node = node[p]
        if value is DEL:
            del node[parts[-1]]
        else:
            node[parts[-1]] = value
    return d


def test_full_scenario_parses_with_defaults(tmp_path: Path) -> None:
    f = tmp_path / "pour.yaml"
    f.write_text(FULL)
    scn = load_scenario(f)
    assert scn.name == "pour_water" and scn.seed == 4 and scn.path == str(f) and scn.time_s == 60.0
    assert load_scenario(f, seed=9).seed == 9
    assert scn.camera.width == 640 and scn.camera.near == 0.05 and scn.camera.depth_noise_m == 0.001
    cup, bowl, oven, apple = scn.objects
    assert cup.size == {"radius": 0.035, "height": 0.09, "wall": 0.005}
    assert cup.color == NAMED_COLORS["red"] and cup.color_name == "red" and cup.contents == {"particles": 40}
    assert bowl.size == TYPE_SIZES["bowl"] and bowl.color_name == "yellow" and bowl.mass == 0.25
    assert bowl.friction == 0.9 and not bowl.fixed and bowl.joint is None
    assert oven.fixed and oven.joint == {"start": 0.25}
    assert apple.shape == "apple" and apple.color == (0.2, 0.8, 0.1) and apple.color_name == "green"
    assert [s.to_dict() for s in scn.steps or []] == BASE["steps"]
    assert [p.to_dict() for p in scn.success][0] == BASE["success"][0]
    assert scn.success[2].args["direction"] == [1.0, 0.0, 0.0]
    assert scn.randomize.position_jitter_m == 0.03 and scn.randomize.yaw_jitter_deg == 20.0


def test_minimal_scenario_defaults() -> None:
    scn = load_scenario_text("version: 1\nname: m\nscene: {objects: [{id: b, type: block, position: [0.5, 0, 0]}]}\n"
                             "instruction: pick up the block\n")
    assert scn.steps is None and scn.success == [] and scn.seed == 0 and scn.time_s == 60.0
    assert scn.camera.width == 320 and scn.objects[0].size == TYPE_SIZES["block"]


CASES: list[tuple[str, dict[str, Any], str, tuple[str, ...]]] = [
    ("top_unknown", mutated(("instructions", "x")), "instructions", ("not a known top-level key", "`instruction`")),
    ("scene_unknown", mutated(("scene.object", [])), "scene.object", ("scene key", "`objects`")),
    ("camera_unknown", mutated(("scene.camera.fov", 50)), "scene.camera.fov", ("camera key", "`fov_deg`")),
    ("object_unknown", mutated(("scene.objects.1.colour", "red")), "scene.objects[1].colour", ("`color`",)),
    ("randomize_unknown", mutated(("scene.randomize.yaw_jitter", 5)), "scene.randomize.yaw_jitter",
     ("`yaw_jitter_deg`",)),
    ("limits_unknown", mutated(("limits.time", 5)), "limits.time", ("`time_s`",)),
    ("size_unknown", mutated(("scene.objects.0.size", {"radious": 0.03})), "scene.objects[0].size.radious",
     ("`radius`", "radius (default 0.032)")),
    ("version_missing", mutated(("version", DEL)), "version", ("is missing", "version: 1")),
    ("version_2", mutated(("version", 2)), "version", ("2 is not a supported version",)),
    ("version_bool", mutated(("version", True)), "version", ("True is not a supported version",)),
    ("name_missing", mutated(("name", DEL)), "name", ("is missing",)),
    ("name_bad", mutated(("name", "pour water!")), "name", ("may only contain", "name: pour_water.")),
    ("seed_negative", mutated(("seed", -1)), "seed", ("[0, 4294967295]",)),
    ("seed_huge", mutated(("seed", 2**64)), "seed", ("[0, 4294967295]", "18446744073709551616")),
    ("seed_float", mutated(("seed", 1.5)), "seed", ("whole number",)),
    ("position_len", mutated(("scene.objects.1.position", [0.5, 0.1])), "scene.objects[1].position",
     ("3 numbers", "position: [0.5, 0.1, 0.0]")),
    ("position_text", mutated(("scene.objects.1.position", "0.5 0.1 0")), "scene.objects[1].position", ("3 numbers",)),
    ("bool_number", mutated(("scene.objects.1.position", [0.5, True, 0.0])), "scene.objects[1].position[1]",
     ("must be a number", "bool", "true/false are not numbers")),
    ("nan", mutated(("scene.objects.1.yaw_deg", float("nan"))), "scene.objects[1].yaw_deg", ("finite",)),
    ("inf_camera", mutated(("scene.camera.position", [1.1, float("inf"), 0.7])), "scene.camera.position[1]",
     ("finite",)),
    ("exp_text", mutated(("scene.camera.depth_noise_m", "1e-3")), "scene.camera.depth_noise_m",
     ("read as text", "0.001")),
    ("negative_size", mutated(("scene.objects.0.size", {"radius": -0.03})), "scene.objects[0].size.radius",
     ("(0, 2]", "-0.03")),
    ("wall_too_thick", mutated(("scene.objects.0.size", {"wall": 0.05})), "scene.objects[0].size.wall",
     ("no room",)),
    ("zero_mass", mutated(("scene.objects.1.mass", 0)), "scene.objects[1].mass", ("(0, 100]",)),
    ("friction_high", mutated(("scene.objects.1.friction", 7)), "scene.objects[1].friction", ("(0, 5]",)),
    ("camera_width_float", mutated(("scene.camera.width", 640.0)), "scene.camera.width", ("whole number", "width: 640")),
    ("camera_width_small", mutated(("scene.camera.width", 16)), "scene.camera.width", ("[32, 1920]",)),
    ("camera_fov", mutated(("scene.camera.fov_deg", 150)), "scene.camera.fov_deg", ("(10, 150)",)),
    ("camera_far", mutated(("scene.camera.far", 0.01)), "scene.camera.far", ("greater than near",)),
    ("bad_id", mutated(("scene.objects.1.id", "Red Bowl")), "scene.objects[1].id", ("not a valid id", "red_bowl")),
    ("duplicate_id", mutated(("scene.objects.1.id", "cup")), "scene.objects[1].id",
     ("already the id of scene.objects[0]", "cup_2")),
    ("bad_type", mutated(("scene.objects.1.type", "bowll")), "scene.objects[1].type", ("`bowl`",)),
    ("alias_type", mutated(("scene.objects.1.type", "cube")), "scene.objects[1].type", ("`block`",)),
    ("type_missing", mutated(("scene.objects.1.type", DEL)), "scene.objects[1].type", ("is missing",)),
    ("bad_color", mutated(("scene.objects.1.color", "redd")), "scene.objects[1].color", ("`red`",)),
    ("color_255", mutated(("scene.objects.1.color", [255, 0, 0])), "scene.objects[1].color",
     ("0..1", "[1.00, 0.00, 0.00]")),
    ("color_len", mutated(("scene.objects.1.color", [1, 0])), "scene.objects[1].color", ("[r, g, b]",)),
    ("contents_on_block", mutated(("scene.objects.1.type", "block"), ("scene.objects.1.contents", {"particles": 5})),
     "scene.objects[1].contents", ("only for types cup, mug, bowl, basket, bottle", "is a block", "Remove `contents`")),
    ("particles_many", mutated(("scene.objects.0.contents", {"particles": 1000})),
     "scene.objects[0].contents.particles", ("[1, 400]",)),
    ("joint_on_cup", mutated(("scene.objects.0.joint", {"start": 0.5})), "scene.objects[0].joint",
     ("only for types oven, cabinet, drawer", "Remove `joint`")),
    ("joint_range", mutated(("scene.objects.2.joint", {"start": 1.5})), "scene.objects[2].joint.start", ("[0, 1]",)),
    ("shape_on_cup", mutated(("scene.objects.0.shape", "apple")), "scene.objects[0].shape", ("only for type fruit",)),
    ("bad_shape", mutated(("scene.objects.3.shape", "banan")), "scene.objects[3].shape", ("`banana`",)),
    ("z_high", mutated(("scene.objects.1.position", [0.55, 0.15, 0.7])), "scene.objects[1].position[2]",
     ("z = 0.7",)),
    ("out_of_reach_far", mutated(("scene.objects.1.position", [1.2, 0.0, 0.0])), "scene.objects[1].position",
     ("`bowl`", "out of the arm's reach: it is 1.20 m from the robot base")),
    ("out_of_reach_near", mutated(("scene.objects.1.position", [0.1, 0.0, 0.0])), "scene.objects[1].position",
     ("0.10 m",)),
    ("out_of_reach_side", mutated(("scene.objects.1.position", [0.4, 0.5, 0.0])), "scene.objects[1].position",
     ("|y| = 0.50",)),
    ("overlap", mutated(("scene.objects.1.position", [0.52, -0.10, 0.0])), "scene.objects[1].position",
     ("`bowl` overlaps `cup`", "0.028 m apart", "Move one")),
    ("objects_empty", mutated(("scene.objects", [])), "scene.objects", ("non-empty list",)),
    ("object_not_mapping", mutated(("scene.objects.1", "bowl")), "scene.objects[1]", ("must be a mapping",)),
    ("jitter_negative", mutated(("scene.randomize.position_jitter_m", -0.1)), "scene.randomize.position_jitter_m",
     ("[0, 0.1]",)),
    ("step_unknown_id", mutated(("steps.1.target", "bwl")), "steps[1].target", ("`bwl` is not an object", "bowl")),
    ("step_bad_op", mutated(("steps.0.op", "grab")), "steps[0].op", ("not a known operation",)),
    ("steps_empty", mutated(("steps", [])), "steps", ("non-empty list",)),
    ("no_instruction_no_steps", mutated(("instruction", DEL), ("steps", DEL)), "instruction", ("no `steps`",)),
    ("instruction_empty", mutated(("instruction", "  ")), "instruction", ("non-empty text",)),
    ("success_unknown_id", mutated(("success.1.what", "bowel")), "success[1].what", ("`bowel`", "`bowl`")),
    ("success_bad_predicate", mutated(("success.1.predicate", "uprite")), "success[1].predicate", ("`upright`",)),
    ("success_unknown_key", mutated(("success.1.tilt", 3)), "success[1].tilt", ("`upright` key",)),
    ("success_missing_key", mutated(("success.0.container", DEL)), "success[0].container", ("is missing", "container: bowl")),
    ("fraction_no_contents", mutated(("success.0.what", "bowl.contents")), "success[0].what", ("has no contents",)),
    ("fraction_plain_id", mutated(("success.0.what", "cup")), "success[0].what", ("cup.contents",)),
    ("fraction_range", mutated(("success.0.at_least", 1.5)), "success[0].at_least", ("[0, 1]",)),
    ("tilt_range", mutated(("success.1.max_tilt_deg", 180)), "success[1].max_tilt_deg", ("(0, 180)",)),
    ("direction_zero", mutated(("success.2.direction", [0, 0, 0])), "success[2].direction", ("zero vector",)),
    ("direction_word", mutated(("success.2.direction", "towards_robot")), "success[2].direction", ("`toward_robot`",)),
    ("joint_fraction_type", mutated(("success.3.what", "cup")), "success[3].what", ("type oven, cabinet, drawer",)),
    ("joint_fraction_bound", mutated(("success.3.at_most", DEL)), "success[3].at_least", ("`at_least` or `at_most`",)),
    ("success_same_object", mutated(("success.0.container", "cup")), "success[0].container", ("same object",)),
    ("time_limit", mutated(("limits.time_s", 0)), "limits.time_s", ("(0, 3600]",)),
    ("description_type", mutated(("description", 5)), "description", ("must be text",)),
]


@pytest.mark.parametrize("data,key,fragments", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_malformed_scenarios(data: dict[str, Any], key: str, fragments: tuple[str, ...]) -> None:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data, "scenarios/x.yaml")
    e = info.value
    assert e.key == key and e.file == "scenarios/x.yaml"
    text = str(e)
    assert text.startswith(f"scenarios/x.yaml: {key}: ") and "\n" not in text and "Traceback" not in text
    for frag in fragments:
        assert frag in text, text


def test_message_reads_well() -> None:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(mutated(("scene.objects.1.position", [0.5, 0.1])), "scenarios/x.yaml")
    assert str(info.value) == ("scenarios/x.yaml: scene.objects[1].position: must be a list of 3 numbers [x, y, z] "
                               "in metres, got [0.5, 0.1]. Write e.g. position: [0.5, 0.1, 0.0].")
    e2 = pickle.loads(pickle.dumps(info.value))
    assert str(e2) == str(info.value) and e2.key == info.value.key


@pytest.mark.parametrize("text,key,fragment", [
    ("", "", "empty"),
    ("# only a comment\n", "", "empty"),
    ("- 1\n- 2\n", "", "must be a mapping"),
    ("just text\n", "", "must be a mapping"),
    ("version: 1\nname: [unclosed\n", "line 3", "not valid YAML"),
    ("version: 1\n  name: x\n bad: indentation\n", "line 2", "not valid YAML"),
    ("version: 1\nname: a\nname: b\n", "name", "appears twice"),
], ids=["empty", "comment_only", "list_doc", "scalar_doc", "syntax_flow", "syntax_indent", "duplicate_key"])
def test_text_level_errors(text: str, key: str, fragment: str) -> None:
    with pytest.raises(ScenarioError) as info:
        load_scenario_text(text, "t.yaml")
    assert info.value.key == key and fragment in str(info.value)


def test_python_tag_is_not_executed(tmp_path: Path) -> None:
    marker = tmp_path / "pwned"
    f = tmp_path / "evil.yaml"
    f.write_text(f"version: 1\nname: !!python/object/apply:os.system ['touch {marker}']\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(f)
    assert not marker.exists()
    assert info.value.key == "line 2" and "not allowed" in str(info.value) and "`!!python/object/apply:os.system`" in str(info.value)


def test_file_level_errors(tmp_path: Path) -> None:
    big = tmp_path / "big.yaml"
    big.write_text("version: 1\n" + "#" * (MAX_BYTES + 10) + "\n")
    with pytest.raises(ScenarioError, match="larger than 256 KiB"):
        load_scenario(big)
    with pytest.raises(ScenarioError, match="larger than 256 KiB"):
        load_scenario_text("x" * (MAX_BYTES + 1))
    with pytest.raises(ScenarioError, match="cannot be read"):
        load_scenario(tmp_path / "missing.yaml")
    (tmp_path / "bin.yaml").write_bytes(b"version: 1\nname: \xff\xfe\n")
    with pytest.raises(ScenarioError, match="UTF-8"):
        load_scenario(tmp_path / "bin.yaml")
    (tmp_path / "ok.yaml").write_text(FULL)
    with pytest.raises(ScenarioError, match="--seed"):
        load_scenario(tmp_path / "ok.yaml", seed=-3)


def _assert_valid_layout(scn: Any) -> None:
    objs = scn.objects
    for i, a in enumerate(objs):
        assert reach_problem(a.type, a.position) is None
        for b in objs[i + 1:]:
            assert overlap_m(a, a.position, b, b.position) <= OVERLAP_TOL_M


def test_randomization_deterministic_and_varied() -> None:
    scn = parse_scenario(BASE, "r.yaml")
    a, b, c = apply_randomization(scn, 1), apply_randomization(scn, 1), apply_randomization(scn, 2)
    assert [o.position for o in a.objects] == [o.position for o in b.objects]
    assert [o.yaw_deg for o in a.objects] == [o.yaw_deg for o in b.objects]
    assert [o.position for o in a.objects] != [o.position for o in c.objects]
    assert a.seed == 1 and c.seed == 2 and scn.objects[0].position == (0.5, -0.12, 0.0)  # original untouched
    for orig, moved in zip(scn.objects, a.objects):
        d = math.hypot(moved.position[0] - orig.position[0], moved.position[1] - orig.position[1])
        if orig.fixed:
            assert moved.position == orig.position and moved.yaw_deg == orig.yaw_deg
        else:
            assert d <= 0.03 + 1e-12 and abs(moved.yaw_deg - orig.yaw_deg) <= 20
            assert moved.position[2] == orig.position[2]


def test_randomization_never_overlaps_tight_scene() -> None:
    # three cups in a row, 1 mm clearance between footprints; jitter much larger than the gap
    r = footprint_radius("cup", TYPE_SIZES["cup"])
    objs = [{"id": f"c{i}", "type": "cup", "position": [0.5, -0.1 + i * (2 * r + 0.001), 0.0]} for i in range(3)]
    data = {"version": 1, "name": "tight", "instruction": "x",
            "scene": {"objects": objs, "randomize": {"position_jitter_m": 0.05, "yaw_jitter_deg": 180}}}
    scn = parse_scenario(data)
    for seed in range(40):
        _assert_valid_layout(apply_randomization(scn, seed))


def test_randomization_noop_without_jitter() -> None:
    data = mutated(("scene.randomize", {}))
    scn = parse_scenario(data)
    out = apply_randomization(scn, 5)
    assert out is not scn and [o.position for o in out.objects] == [o.position for o in scn.objects]
    with pytest.raises(ScenarioError):
        apply_randomization(scn, -1)
