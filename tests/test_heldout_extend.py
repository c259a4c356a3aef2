"""The held-out set's extension (`flow.evaluate.extend_heldout`, `pick_spread`), the shipped set's coverage and
the latency benchmark's query building (benchmarks/flow/latency.py). Tiny synthetic clips, offline."""
from __future__ import annotations

import collections
import importlib.util
import json
import os
from pathlib import Path

import numpy as np
import pytest

from bridgeact.flow.evaluate import DEFAULT_DATA, extend_heldout, load_split, pick_spread, write_heldout
from bridgeact.flow.synthetic import make_synthetic

TEN_OPS = {"pickup", "place", "open", "close", "push", "pull", "pour", "press", "hang_on", "cut"}


def _clips(op: str, demo: str, n: int, seed: int) -> list[dict]:
    out = make_synthetic(n, seed=seed, n_scene=16, n_tool=4, n_target=12)
    for i, s in enumerate(out):
        s.update(op=op, episode=f"{demo}_{['static', 'ego'][i % 2]}", object_instance=f"{op}_07")
    return out


def test_extend_keeps_the_old_clips_and_appends(tmp_path):
    root = str(tmp_path / "h")
    old = _clips("pull", "pull_0001_00000", 3, 0)
    write_heldout(old, root, source="first")
    man = json.load(open(os.path.join(root, "manifest.json")))
    man["build"] = {"snap_contact": {"ops": ["press"]}}
    json.dump(man, open(os.path.join(root, "manifest.json"), "w"))
    before = load_split(root, "test")
    new = _clips("pour", "pour_0944_00000", 2, 1)
    out = extend_heldout(root, new, source="second")
    back = load_split(root, "test")
    assert len(back) == 5 and out["n"] == 5 and out["split"]["test"] == list(range(5))
    for a, b in zip(before, back[:3]):  # the old clips keep their index and values exactly (float16 scene too)
        for k in ("scene", "tool", "target", "flow"):
            np.testing.assert_array_equal(a[k], b[k])
        assert a["op"] == b["op"] and a["episode"] == b["episode"]
    np.testing.assert_array_equal(back[3]["flow"], new[0]["flow"])
    assert [p["n"] for p in out["parts"]] == [3, 2] and out["parts"][1] == {"source": "second", "start": 3, "n": 2}
    assert out["build"] == {"snap_contact": {"ops": ["press"]}}
    assert out["object_instances"] == ["pour_07", "pull_07"]


def test_pick_spread_caps_each_demonstration_and_spaces_evenly():
    samples = (_clips("pour", "pour_0944_00000", 9, 0) + _clips("pour", "pour_0944_00001", 2, 1)
               + _clips("pickup", "place_0998_00001", 4, 2) + _clips("place", "place_0998_00001", 5, 3))
    picked = pick_spread(samples, ("pour", "place"), 3)
    ids = [id(s) for s in picked]
    assert ids == [id(samples[i]) for i in (0, 4, 8, 9, 10, 15, 17, 19)]
    assert collections.Counter(s["op"] for s in picked) == {"pour": 5, "place": 3}


@pytest.mark.skipif(not os.path.exists(os.path.join(DEFAULT_DATA, "manifest.json")), reason="no shipped held-out set")
def test_shipped_heldout_covers_the_ten_ops():
    man = json.load(open(os.path.join(DEFAULT_DATA, "manifest.json")))
    ops = collections.Counter(str(o) for o in np.load(os.path.join(DEFAULT_DATA, man["shards"][0]))["op"])
    assert set(ops) == TEN_OPS and min(ops.values()) >= 11 and ops["pour"] >= 15 and ops["place"] >= 15
    assert man["parts"][0] == {"source": man["parts"][0]["source"], "start": 0, "n": 293}


def _latency_module():
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "flow" / "latency.py"
    spec = importlib.util.spec_from_file_location("flow_latency", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_latency_queries_are_the_closed_loops():
    lat = _latency_module()
    samples = _clips("pull", "pull_0001_00000", 3, 0) + _clips("cut", "cut_0001_00000", 2, 1)
    mix = lat.one_per_op(samples, 4)
    assert [s["op"] for s in mix] == ["cut", "pull", "cut", "pull"]
    qs = lat.closed_loop_queries(mix, 128, 8)
    assert all(len(q.tool) == 96 and len(q.target) == 32 and len(q.scene) == 8 for q in qs)
    assert lat.stats([0.001, 0.002, 0.003]) == {"median_ms": 2.0, "p90_ms": 2.8}


def test_a_longer_baseline_flow_is_cut_to_the_clip_horizon():
    from bridgeact.flow.evaluate import _on_horizon

    class _Arc:  # 10 frames, frame t at x = t
        def predict(self, q, seed=0):
            return np.broadcast_to(np.arange(10.0)[None, :, None], (2, 10, 3)).copy()

    flow = _on_horizon(_Arc(), 4).predict(None)
    assert flow.shape == (2, 4, 3) and flow[0, :, 0].tolist() == [0.0, 3.0, 6.0, 9.0]
