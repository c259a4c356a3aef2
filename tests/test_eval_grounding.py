"""`bridgeact eval-grounding`: the contract's JSON, the oracle as the upper bound, camera grounders
never handed the simulator's labels."""
import json

import numpy as np
import pytest

from bridgeact.grounding.base import Grounder, GroundingError
from bridgeact.runtime.eval_grounding import evaluate, main
from bridgeact.runtime.grounding_scenes import scenes

KEYS = {"n", "top1", "object_iou_median", "part_iou_median", "relational_top1", "absent_rejected",
        "ambiguous_flagged", "latency_ms"}


@pytest.fixture(scope="module")
def one_scene():
    from tests.conftest import ROOT

    return list(scenes(ROOT / "scenarios/pickup_mug.yaml", "test", 1, 4))


def test_contract_json_and_the_oracle_upper_bound(tmp_path, one_scene):
    from tests.conftest import ROOT

    out = tmp_path / "g.json"
    assert main(["--split", "test", "--count", "1", "--seed", "4", "--grounder", "oracle", "rgbd",
                 "--scenarios", str(ROOT / "scenarios/pickup_mug.yaml"), "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["default"] == "rgbd" and set(d["grounders"]) == {"oracle", "rgbd"}
    for s in d["grounders"].values():
        assert set(s) == KEYS and s["n"] > 5
        assert all(np.isnan(v) or 0 <= v <= 1 for k, v in s.items() if k not in ("n", "latency_ms"))
    o = d["grounders"]["oracle"]
    assert o["top1"] == 1.0 and o["object_iou_median"] == 1.0 and o["absent_rejected"] == 1.0


def test_camera_grounders_get_no_labels(one_scene):
    seen = []

    class Spy(Grounder):
        def ground(self, obs, object_id, text, part=None):
            seen.append((obs.seg is None and obs.labels is None, obs.rgb.shape))
            raise GroundingError("nothing")

    summary, kinds = evaluate({"spy": Spy()}, one_scene, "test")
    assert seen and all(no_labels for no_labels, _ in seen)
    assert summary["spy"]["top1"] == 0.0 and summary["spy"]["absent_rejected"] == 1.0


def test_bad_grounder_name_exits_2(tmp_path, capsys):
    assert main(["--count", "1", "--grounder", "nope", "--json", str(tmp_path / "x.json")]) == 2
    assert "not a grounder" in capsys.readouterr().err


def test_training_writes_a_checkpoint_the_grounder_loads(tmp_path, one_scene):
    """Three steps of training on one recorded scene (hash phrase encoder, a tiny network)."""
    from bridgeact.grounding.learned.data import frame_example, stack
    from bridgeact.grounding.learned.grounder import LearnedGrounder
    from bridgeact.grounding.learned.model import GroundingNetConfig
    from bridgeact.grounding.learned.segments import SegmentConfig
    from bridgeact.grounding.learned.train import train

    _, seed, obs, objects = one_scene[0]
    ex = frame_example(obs, objects, "test", seed)
    assert ex is not None and ex.texts and (ex.seg_object >= 0).any()
    texts: dict[str, int] = {}
    arrays = stack([ex] * 20, SegmentConfig().max_segments, texts)  # 20 frames: one goes to the held-out check
    out = tmp_path / "g.safetensors"
    cfg = GroundingNetConfig(d=16, n_layers=1, n_heads=2, text_dim=32, point_hidden=16)
    best = train(arrays, [t for t, _ in sorted(texts.items(), key=lambda kv: kv[1])], out, cfg, SegmentConfig(),
                 "hash", minutes=5, B=4, Q=2, max_steps=3, log=lambda *_: None)
    assert out.is_file() and set(best) <= {"plain", "synonym", "relational", "unseen_colour", "part", "absent",
                                           "ambiguous"}
    g = LearnedGrounder(weights=str(out))
    assert g.record["steps"] == 3
    try:
        g.ground(replace_labels(obs), objects[0].id, "the mug")
    except GroundingError:
        pass


def replace_labels(obs):
    from dataclasses import replace

    return replace(obs, seg=None, labels=None)


def test_twins_add_a_scaled_same_word_lookalike_and_zero_keeps_the_default_scenes():
    from tests.conftest import ROOT

    from bridgeact.runtime.grounding_scenes import sample_scenario
    from bridgeact.spec import TYPE_SIZES

    path = ROOT / "scenarios/pickup_mug.yaml"
    for seed in range(3):
        plain, plain_names = sample_scenario(path, "train", seed)
        zero, zero_names = sample_scenario(path, "train", seed, twins=0.0)
        assert plain_names == zero_names
        assert [(o.id, o.type, o.position, o.color) for o in plain.objects] == \
            [(o.id, o.type, o.position, o.color) for o in zero.objects]
        scn, names = sample_scenario(path, "train", seed, twins=1.0)
        objs = {o.id: o for o in scn.objects}
        twin = objs["distractor_0"]
        same = [o for o in scn.objects if o.id != twin.id and o.type == twin.type and names[o.id] == names[twin.id]
                and not o.id.startswith("distractor_")]
        assert same, f"seed {seed}: no object of the twin's type and colour word"
        ratio = max(v for k, v in twin.size.items() if k != "wall") / \
            max(v for k, v in TYPE_SIZES[twin.type].items() if k != "wall")
        assert not 0.75 < ratio < 1.25, f"seed {seed}: twin scale {ratio:.2f} is not an off-catalogue scale"
    with pytest.raises(ValueError, match="`twins` must be in"):
        sample_scenario(path, "train", 0, twins=1.5)
