"""runtime.generate: the scene generator — loadable, reachable, collision-free, deterministic, the
splits disjoint by construction, bad input refused (offline; no physics is stepped)."""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest

from bridgeact.runtime.generate import geometry as G
from bridgeact.runtime.generate import kinematics, ranges, reach
from bridgeact.runtime.generate.cli import main
from bridgeact.runtime.generate.generator import GROUPS, OPS_ALL, generate, parse_ops
from bridgeact.runtime.generate.writer import dumps, write_all
from bridgeact.runtime.scenario import ScenarioError, load_scenario, load_scenario_text, parse_scenario
from bridgeact.spec import NAMED_COLORS, TYPE_SIZES, footprint_radius, nearest_color_name

N_PER_OP = 1000


def _split_of_size(o) -> set[str]:
    fixed = o.type in ranges.FIXED_SCALED
    lo, _, w = (*ranges.FURNITURE_SCALE, ranges.FURNITURE_BIN) if fixed else (*ranges.MOVABLE_SCALE, ranges.MOVABLE_BIN)
    out = set()
    for k, v in o.size.items():
        if k != "wall":
            f = v / TYPE_SIZES[o.type][k]
            out.add(ranges.SPLITS[int(math.floor((f - lo) / w + 1e-6)) % 2])
    return out


@pytest.fixture(scope="module")
def thousand(tmp_path_factory) -> dict[str, list]:
    """1,000 train scenes per op and of multi, written to a folder (timed: the generation and the write)."""
    out = tmp_path_factory.mktemp("gen")
    t0 = time.perf_counter()
    scenes = {g: generate([g], N_PER_OP, 3, "train") for g in (*OPS_ALL, "multi")}
    write_all([(s.file, s.text) for ss in scenes.values() for s in ss], out)
    took = time.perf_counter() - t0
    print(f"generated and wrote {sum(map(len, scenes.values()))} scenes in {took:.1f} s")
    return {"dir": out, "scenes": scenes, "seconds": took}


def test_thousand_scenes_per_op_load_and_are_collision_free(thousand):
    for group, scenes in thousand["scenes"].items():
        assert len(scenes) == N_PER_OP
        for s in scenes:
            scn = load_scenario(thousand["dir"] / s.file)
            assert scn.instruction and scn.success
            assert (scn.steps is not None) == (group != "multi"), s.file
            objs = scn.objects
            for i, a in enumerate(objs):
                for b in objs[:i]:
                    need = footprint_radius(a.type, a.size) + footprint_radius(b.type, b.size)
                    assert math.dist(a.position[:2], b.position[:2]) >= need, (s.file, a.id, b.id)


def test_thousand_scenes_per_op_are_reachable(thousand):
    """The files as written (not the generator's in-memory copies) pass the reach check: every 10th scene."""
    for group, scenes in thousand["scenes"].items():
        sample = scenes[::10]
        loaded = [load_scenario(thousand["dir"] / s.file) for s in sample]
        verdict = reach.unreachable([(scn.objects, s.plan) for scn, s in zip(loaded, sample)])
        assert verdict == [None] * len(sample), (group, [v for v in verdict if v][:3])


def test_generation_is_fast(thousand):
    assert thousand["seconds"] < 240, thousand["seconds"]  # 11,000 scenes; about a minute on an idle 2-core box


def test_same_arguments_same_bytes_and_count_independent():
    a = generate(["place", "multi"], 6, 11, "test")
    b = generate(["place", "multi"], 6, 11, "test")
    assert [(x.file, x.text) for x in a] == [(x.file, x.text) for x in b]
    short = generate(["multi"], 2, 11, "test")
    assert [x.text for x in short] == [x.text for x in a[6:8]]  # scene i depends on (seed, op, split, i) only
    other = generate(["place"], 6, 12, "test")
    assert all(x.text != y.text for x, y in zip(a, other))


def test_cli_writes_identical_files_twice(tmp_path):
    args = ["--ops", "pour,cut", "--count", "3", "--seed", "5", "--split", "train", "--quiet"]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    assert main([*args, "--out", str(tmp_path / "b")]) == 0
    fa, fb = sorted((tmp_path / "a").iterdir()), sorted((tmp_path / "b").iterdir())
    assert [f.name for f in fa] == [f.name for f in fb] and len(fa) == 6
    assert all(x.read_bytes() == y.read_bytes() for x, y in zip(fa, fb))


def test_splits_are_disjoint_by_construction():
    for split in ranges.SPLITS:
        other = ranges.SPLITS[1 - ranges.SPLITS.index(split)]
        for s in generate(list(OPS_ALL) + ["multi"], 15, 0, split):
            scn = load_scenario_text(s.text, s.file)
            for o in scn.objects:
                assert _split_of_size(o) == {split}, (s.file, o.id, o.size)
                assert ranges.in_split_cell(o.position[0], o.position[1], split), (s.file, o.id)
                assert not ranges.in_split_cell(o.position[0], o.position[1], other)
                named = [n for n, rgb in NAMED_COLORS.items() if tuple(rgb) == tuple(o.color)]
                if named:
                    assert set(named) & set(ranges.NAMED_SETS[split]), (s.file, o.id, named)
                else:
                    import colorsys

                    hue = colorsys.rgb_to_hsv(*o.color)[0] * 360
                    assert int(hue // ranges.HUE_BAND_DEG) % 2 == ranges.SPLITS.index(split), (s.file, o.id, hue)
    assert not set(ranges.NAMED_SETS["train"]) & set(ranges.NAMED_SETS["test"])


def test_every_role_filler_appears():
    seen: dict[str, set] = {}
    for s in generate(list(OPS_ALL), 60, 1, "train"):
        scn = load_scenario_text(s.text, s.file)
        by = {o.id: o for o in scn.objects}
        for st in scn.steps or []:
            seen.setdefault(f"{st.op}.target", set()).add(by[st.target].shape or by[st.target].type)
            if st.tool:
                seen.setdefault(f"{st.op}.tool", set()).add(by[st.tool].type)
    furniture = {"drawer", "cabinet", "oven"}
    assert furniture <= seen["open.target"] and furniture <= seen["close.target"]
    assert {"cup", "mug", "bowl"} <= seen["pour.tool"]
    assert {"plate", "bowl", "basket", "drawer"} <= seen["place.target"]
    assert {"bowl", "basket", "block", "cup", "mug"} <= seen["pickup.target"]
    assert {"apple", "orange", "banana"} <= seen["cut.target"]


def test_same_type_distractors_are_named_by_colour():
    n = 0
    for s in generate(list(OPS_ALL), 30, 2, "train"):
        scn = load_scenario_text(s.text, s.file)
        for st in scn.steps or []:
            for oid in (st.target, st.tool):
                if oid is None:
                    continue
                o = scn.object(oid)
                same = [q for q in scn.objects if (q.shape or q.type) == (o.shape or o.type)]
                if len(same) > 1:
                    n += 1
                    assert len({q.color_name for q in same}) == len(same), s.file
                    assert f"{o.color_name} {o.shape or o.type}" in scn.instruction.lower(), (s.file, scn.instruction)
    assert n > 10


@pytest.mark.parametrize("argv, option", [
    (["--ops", "fly"], "--ops"), (["--count", "0"], "--count"), (["--seed", "-1"], "--seed"),
    (["--split", "val"], "--split"),
])
def test_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, argv, option):
    base = {"--ops": "all", "--count": "2", "--seed": "0", "--split": "train", "--out": str(tmp_path / "out")}
    base.update(dict(zip(argv[::2], argv[1::2])))
    assert main([x for kv in base.items() for x in kv]) == 2
    err = capsys.readouterr().err
    assert option in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists() and list(tmp_path.iterdir()) == []


def test_unwritable_out_exits_2_and_writes_nothing(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["--ops", "press", "--count", "2", "--seed", "0", "--split", "train", "--out",
                 str(blocker / "sub")]) == 2
    assert "--out" in capsys.readouterr().err
    assert main(["--ops", "press", "--count", "2", "--seed", "0", "--split", "train", "--out", str(blocker)]) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_parse_ops():
    assert parse_ops("all") == list(OPS_ALL) and parse_ops("multi,cut") == ["multi", "cut"]
    assert set(GROUPS) == set(OPS_ALL) | {"multi"}
    with pytest.raises(ValueError, match="fly"):
        parse_ops("cut,fly")


def test_writer_round_trips():
    doc = {"version": 1, "name": "x", "description": "a: b, #c", "scene": {
        "objects": [{"id": "cup", "type": "cup", "color": [0.1, 0.2, 1e-05], "position": [0.5, 0.0, 0.0]}]},
        "instruction": "Say \"on\".", "success": [{"predicate": "on", "what": "cup", "support": "cup_2"}],
        "limits": {"time_s": 30.0}}
    import yaml

    assert yaml.safe_load(dumps(doc)) == doc


def test_geometry_matches_the_simulator():
    """The generator's part frames (handles at a joint fraction, peg, blade, mug ring) are the built objects'."""
    from bridgeact.runtime._pb import p
    from bridgeact.runtime.objects import BUILDERS
    from bridgeact.runtime.shapes import link_frame

    rng = np.random.default_rng(0)
    cid = p.connect(p.DIRECT)
    try:
        for t in ("oven", "cabinet", "drawer", "hook", "knife", "mug"):
            size = {k: v * (1 if k == "wall" else rng.uniform(0.8, 1.2)) for k, v in TYPE_SIZES[t].items()}
            doc = {"id": "o", "type": t, "position": [0.6, 0.1, 0.0], "yaw_deg": 25.0, "size": size}
            scn = parse_scenario({"version": 1, "name": "x", "scene": {"objects": [doc]}, "instruction": "x"})
            spec = scn.objects[0]
            b = BUILDERS[t](spec, cid)
            if b.joint is not None:
                lo, hi = b.joint_range
                p.resetJointState(b.body, b.joint, lo + 0.4 * (hi - lo), physicsClientId=cid)
                assert np.allclose(link_frame(b.body, b.parts["handle"], cid), G.handle_frame(spec, 0.4), atol=1e-5)
            if t == "hook":
                root, e, _ = G.peg(spec)
                P = link_frame(b.body, b.parts["peg"], cid)
                assert np.allclose(P[:3, 3], root, atol=1e-5) and np.allclose(P[:3, :3] @ [-1, 0, 0], e, atol=1e-5)
            if t == "knife":
                _, Bl, _ = G.knife_frames(spec)
                assert np.allclose(link_frame(b.body, b.parts["blade"], cid), Bl, atol=1e-5)
            if t == "mug":
                H = link_frame(b.body, b.parts["handle"], cid)
                assert np.allclose((H @ [*b.state["hole_local"], 1.0])[:3], G.mug_hole(spec)[0], atol=1e-5)
    finally:
        p.disconnect(cid)


def test_kinematics_matches_pybullet_and_knows_reach():
    from bridgeact.runtime._pb import p, pybullet_data
    from bridgeact.runtime.robot import HOME_Q, Panda

    cid = p.connect(p.DIRECT)
    p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=cid)
    try:
        robot = Panda(cid)
        q = np.random.default_rng(1).uniform(kinematics.chain().low, kinematics.chain().high, (5, 7))
        for k in range(5):
            robot.reset(q[k])
            assert np.allclose(kinematics.fk(q[k:k + 1])[0], robot.tcp(), atol=1e-6)
        home = kinematics.fk(HOME_Q[None])[0]
        far = home.copy()
        far[:3, 3] = [1.3, 0.0, 0.1]
        assert kinematics.solve(np.stack([home, far])).tolist() == [True, False]
    finally:
        robot.close()
        p.disconnect(cid)


def test_nearest_colour_word_and_loader_names_rgb():
    assert all(nearest_color_name(rgb) == ("gray" if n == "grey" else n) for n, rgb in NAMED_COLORS.items())
    assert nearest_color_name([0.2, 0.8, 0.1]) == "green" and nearest_color_name([0.9, 0.9, 0.92]) == "white"
    scn = load_scenario_text("version: 1\nname: x\nscene:\n  objects: [{id: cup, type: cup, color: [0.1, 0.2, 0.9], "
                             "position: [0.5, 0.0, 0.0]}]\ninstruction: lift the cup\n")
    assert scn.objects[0].color_name == "blue"


def test_scene_light_is_validated_and_rendered():
    base = ("version: 1\nname: x\nscene:\n  camera: {width: 64, height: 48}\n{light}  objects: [{id: cup, type: cup, "
            "position: [0.5, 0.0, 0.0]}]\ninstruction: lift the cup\n")
    for bad, key in (("  light: {direction: [0, 0, 0]}\n", "scene.light.direction"),
                     ("  light: {direction: [0, 0, 1], ambient: 2}\n", "scene.light.ambient"),
                     ("  light: {dir: [0, 0, 1]}\n", "scene.light.dir")):
        with pytest.raises(ScenarioError) as e:
            load_scenario_text(base.replace("{light}", bad))
        assert e.value.key == key
    from bridgeact.runtime.world import World

    imgs = []
    for light in ("", "  light: {direction: [-0.6, 0.6, 0.5], ambient: 0.3, diffuse: 0.6}\n"):
        scn = load_scenario_text(base.replace("{light}", light))
        assert (scn.light is None) == (light == "")
        w = World(scn, renderer="tiny")
        try:
            imgs.append(w.observe().rgb.astype(int))
        finally:
            w.close()
    assert np.abs(imgs[0] - imgs[1]).mean() > 2.0


def test_hand_clearance():
    from bridgeact.runtime.scripted.clearance import first_clear_yaw, hand_hits

    pos = np.array([0.5, 0.0, 0.03])
    beside = (0.5, 0.15, 0.04, 0.04, 0.10)  # a tall box 15 cm to the left
    assert hand_hits(pos, -math.pi / 2, [beside])  # the palm spans ±11 cm along the closing axis (y)
    assert not hand_hits(pos, 0.0, [beside])  # turned 90°: 4 cm half width across
    assert not hand_hits(pos, -math.pi / 2, [(0.5, 0.15, 0.04, 0.04, 0.02)])  # low: under the palm
    assert first_clear_yaw(pos, [-math.pi / 2, -math.pi / 4, 0.0], [beside]) in (-math.pi / 4, 0.0)


def test_benchmark_table_per_op_and_column():
    import importlib.util

    spec = importlib.util.spec_from_file_location("generated_bench", Path(__file__).resolve().parents[1]
                                                  / "benchmarks" / "generated.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    assert bench.group_of("hang_on_test_s0_0003") == "hang_on" and bench.group_of("multi_train_s2_0010") == "multi"
    assert len(bench._configs()) == len(bench.COLUMNS) == 6
    assert bench._configs(["learned"])[0]["grounder"] == "learned"
    assert bench.parse_columns("oracle,default") == ["default", "oracle"]
    for bad in ("nope", "flow_alone", ""):
        with pytest.raises(ValueError):
            bench.parse_columns(bad)
    alone = bench._configs()[1]["param"].split(",")
    assert {"cut.aim=flow", "hang_on.aim=flow", "hang_on.heading=flow", "place.aim=flow", "push.aim=flow"} <= set(alone)
    assert all(p.endswith("=flow") for p in alone) and bench._configs()[0]["param"] == ""

    def run(name, ok, why=""):
        return {"scenario": name, "success": ok, "failure": None if ok else {"op": "pour", "reason": why}}

    reports = [{"results": [run("pour_test_s0_0000", True), run("pour_test_s0_0001", False, "spilled")]}
               for _ in bench.COLUMNS]
    table = bench.summarise(reports, {"multi_test_s0_0000": "planner: refused"}, seeds=1)
    assert table["pour"]["scripted"] == {"success": 1, "runs": 2, "failures": {"pour: spilled": 1}}
    assert table["multi"]["default"]["runs"] == 1 and table["multi"]["oracle"]["success"] == 0
    text = bench.format_table(table)
    assert "pour" in text and "1/2" in text and "planner: refused" in text
    two = bench.summarise(reports[:2], {}, seeds=1, names=["default", "learned"])
    assert set(two["pour"]) == {"default", "learned"} and "oracle" not in bench.format_table(two)


def test_every_task_object_is_in_the_cameras_view(thousand):
    """No generated scene names an object its camera cannot see (runtime/generate/view.py)."""
    from bridgeact.runtime.generate import view

    for group, scenes in thousand["scenes"].items():
        for s in scenes[::5]:
            scn = load_scenario(thousand["dir"] / s.file)
            ids = view.task_ids(s.plan, [p.to_dict() for p in scn.success])
            assert ids and view.out_of_view(scn, ids) is None, s.file


def test_view_check_matches_the_rendered_image():
    """The view check's pinhole model is the camera's: each object's rendered pixels lie inside its projected
    box, and an object moved out of the frame is named."""
    from bridgeact.runtime.generate import view
    from bridgeact.runtime.world import World

    scenes, checked = generate(["place", "open"], 2, 5, "train"), 0
    for s in scenes:
        scn = load_scenario_text(s.text, s.file)
        w = World(scn, renderer="tiny")
        try:
            obs = w.observe()
        finally:
            w.close()
        eye = np.asarray(scn.camera.position)
        for o in scn.objects:
            if o.type in G.FURNITURE_TYPES and (o.joint or {}).get("start", 0.0) > 0.02:
                continue  # an open door or drawer reaches out of the closed box
            vals = [v for v, n in obs.labels.items() if n == o.id or n.startswith(o.id + "/")]
            vv, uu = np.nonzero(np.isin(obs.seg, vals))
            if len(uu) < 20:
                continue
            u, v, _ = view.project(scn.camera, view.box_points(o))
            assert np.percentile(uu, 2) >= u.min() - 3 and np.percentile(uu, 98) <= u.max() + 3, (s.file, o.id)
            assert np.percentile(vv, 2) >= v.min() - 3 and np.percentile(vv, 98) <= v.max() + 3, (s.file, o.id)
            checked += 1
        first = scn.objects[0]
        first.position = (eye[0] + 0.3, eye[1], first.position[2])  # behind the camera
        assert view.out_of_view(scn, [first.id]) is not None
    assert checked >= 8, checked
