"""Success predicates of docs/contracts.md §1 added with the full catalogue: each positive and negative,
with the value reported in the result JSON."""
from __future__ import annotations

import numpy as np
import pytest

from bridgeact.runtime._pb import p
from bridgeact.runtime.predicates import evaluate
from bridgeact.runtime.props_state import set_joint_fraction
from bridgeact.spec import PredicateSpec
from tests._catalogue_scene import make_world
from tests.test_catalogue import _blade_stroke, _press


def _one(w, name, **args):
    (r,) = evaluate(w, [PredicateSpec(name, args)])
    assert r["value"] is not None and np.isfinite(r["value"])
    return r


def test_joint_fraction():
    w = make_world([{"id": "oven", "type": "oven", "position": [0.75, 0.0, 0.0], "joint": {"start": 0.7}}])
    try:
        r = _one(w, "joint_fraction", what="oven", at_least=0.6)
        assert r["holds"] and r["value"] == pytest.approx(0.7, abs=0.03)
        assert not _one(w, "joint_fraction", what="oven", at_most=0.1)["holds"]
        set_joint_fraction(w, "oven", 0.0)
        w.settle(0.2)
        assert _one(w, "joint_fraction", what="oven", at_most=0.1)["holds"]
        assert not _one(w, "joint_fraction", what="oven", at_least=0.6)["holds"]
    finally:
        w.close()


def test_fraction_inside():
    w = make_world([{"id": "cup", "type": "cup", "position": [0.45, -0.12, 0.0], "contents": {"particles": 20}},
                    {"id": "bowl", "type": "bowl", "position": [0.55, 0.15, 0.0]}])
    try:
        r = _one(w, "fraction_inside", what="cup.contents", container="bowl", at_least=0.6)
        assert not r["holds"] and r["value"] == 0.0
        ids = w.objects["cup"].state["particles"]
        for k, i in enumerate(ids[:15]):  # pour 15 of 20 into the bowl by hand
            p.resetBasePositionAndOrientation(i, [0.55 + 0.012 * (k % 4 - 1.5), 0.15 + 0.012 * (k // 4 - 1.5),
                                                  0.03], [0, 0, 0, 1], physicsClientId=w.cid)
        w.settle(0.5)
        r = _one(w, "fraction_inside", what="cup.contents", container="bowl", at_least=0.6)
        assert r["holds"] and r["value"] == pytest.approx(0.75)
    finally:
        w.close()


def test_pressed():
    w = make_world([{"id": "button", "type": "button", "position": [0.5, 0.0, 0.0]}])
    try:
        r = _one(w, "pressed", what="button")
        assert not r["holds"] and r["value"] < 0.1
        _press(w, w.objects["button"], 8.0)
        w.settle(0.3)
        r = _one(w, "pressed", what="button")
        assert r["holds"] and r["value"] >= 1.0  # deepest depression / switch depression
    finally:
        w.close()


def test_cut():
    w = make_world([{"id": "apple", "type": "fruit", "shape": "apple", "position": [0.55, 0.0, 0.0]},
                    {"id": "knife", "type": "knife", "position": [0.45, -0.25, 0.0]}])
    try:
        r = _one(w, "cut", what="apple")
        assert not r["holds"] and r["value"] == 0.0
        top = w.object_aabb("apple")[1][2]
        _blade_stroke(w, "knife", (0.55, 0.0), top + 0.03, 0.0)
        r = _one(w, "cut", what="apple")
        assert r["holds"] and r["value"] == 1.0
    finally:
        w.close()


def test_hung_negative_on_the_table():
    w = make_world([{"id": "mug", "type": "mug", "position": [0.45, -0.15, 0.0]},
                    {"id": "hook", "type": "hook", "position": [0.68, 0.12, 0.0]}])
    try:
        r = _one(w, "hung", what="mug", on="hook")
        assert not r["holds"] and r["value"] < 0.005  # bottom height above the table
    finally:
        w.close()


def _hang_on_peg(w) -> None:
    """Put the mug on the hook's peg by hand, hanging by its handle ring."""
    m, h = w.objects["mug"], w.objects["hook"]
    peg = p.getLinkState(h.body, h.parts["peg"], physicsClientId=w.cid)[4]
    # Mug turned so its handle (+y) hole axis runs along the peg (−x): handle pointing −y after a
    # 180° turn; the ring's top bar rests on the peg 4 cm from its tip.
    R = np.array(p.getMatrixFromQuaternion(p.getQuaternionFromEuler([0, 0, np.pi]))).reshape(3, 3)
    hole_local = np.array([0, m.spec.size["radius"] - 0.002, m.height / 2]) + \
        np.array([0, m.state["hole_local"][0], 0])
    hole_goal = np.array([peg[0] - 0.06, peg[1], peg[2] + 0.006 - m.state["hole_half"][1]])
    base = hole_goal - R @ hole_local
    com = base + R @ np.array([0, 0, 0.3 * m.height])
    p.resetBasePositionAndOrientation(m.body, com.tolist(), p.getQuaternionFromEuler([0, 0, np.pi]),
                                      physicsClientId=w.cid)
    w.settle(1.5)


def test_hung_positive_on_the_peg():
    w = make_world([{"id": "mug", "type": "mug", "position": [0.45, -0.15, 0.0]},
                    {"id": "hook", "type": "hook", "position": [0.68, 0.12, 0.0]}])
    try:
        _hang_on_peg(w)
        r = _one(w, "hung", what="mug", on="hook")
        assert r["holds"], r
        assert r["value"] > 0.05
    finally:
        w.close()


def test_ring_on_peg_measures_the_ring_against_its_rest():
    """The hang_on diagnostic's geometry (benchmarks/flow/hang_aim.py): on the table the ring is far from
    its rest and the peg is not through it; hung by hand, the peg is through it, near the rest, aligned."""
    import sys
    from pathlib import Path

    from bridgeact.runtime.props_state import ring_on_peg

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks" / "flow"))
    from hang_aim import _true_threaded  # the --oracle-release rule on the true ring

    w = make_world([{"id": "mug", "type": "mug", "position": [0.45, -0.15, 0.0]},
                    {"id": "hook", "type": "hook", "position": [0.68, 0.12, 0.0]}])
    try:
        r = ring_on_peg(w, "mug", "hook")
        assert not r["through"] and np.linalg.norm([r["along"], r["across"], r["up"]]) > 0.2
        assert not _true_threaded(w, "mug", "hook", r)
        _hang_on_peg(w)
        r = ring_on_peg(w, "mug", "hook")
        assert r["through"] and r["turn_deg"] < 10, r
        assert abs(r["along"]) < 0.015 and abs(r["across"]) < 0.015 and abs(r["up"]) < 0.015, r
        assert _true_threaded(w, "mug", "hook", r)
        assert not _true_threaded(w, "mug", "hook", dict(r, along=r["along"] + 0.035))  # at the stopper
    finally:
        w.close()


def test_handle_turn_to_peg_is_the_demonstrators_turn():
    """`handle_turn_to_peg` (the scripted hang_on's turn, turn_probe's reference): ~0 hung on the peg,
    and a mug turned by +25° about the vertical needs 25° less."""
    from bridgeact.runtime.props_state import handle_turn_to_peg

    w = make_world([{"id": "mug", "type": "mug", "position": [0.45, -0.15, 0.0]},
                    {"id": "hook", "type": "hook", "position": [0.68, 0.12, 0.0]}])
    try:
        m = w.objects["mug"]
        a = np.degrees(handle_turn_to_peg(w, "mug", "hook"))
        pos, quat = p.getBasePositionAndOrientation(m.body, physicsClientId=w.cid)
        yaw = p.getEulerFromQuaternion(quat)[2]
        p.resetBasePositionAndOrientation(m.body, pos, p.getQuaternionFromEuler([0, 0, yaw + np.radians(25)]),
                                          physicsClientId=w.cid)
        b = np.degrees(handle_turn_to_peg(w, "mug", "hook"))
        assert abs(((b - (a - 25.0)) + 90) % 180 - 90) < 1.0, (a, b)
        _hang_on_peg(w)
        assert abs(np.degrees(handle_turn_to_peg(w, "mug", "hook"))) < 10.0
    finally:
        w.close()


def test_existing_predicates_still_report_values():
    w = make_world([{"id": "block", "type": "block", "position": [0.5, 0.0, 0.0]}])
    try:
        assert not _one(w, "lifted", what="block", min_height_m=0.05)["holds"]
        assert _one(w, "upright", what="block", max_tilt_deg=10)["holds"]
        assert not _one(w, "held", what="block")["holds"]
    finally:
        w.close()


def test_inside_an_open_drawer_is_inside_its_tray():
    w = make_world([{"id": "drawer", "type": "drawer", "position": [0.72, 0.0, 0.0], "yaw_deg": 20.0,
                     "joint": {"start": 1.0}},
                    {"id": "block", "type": "block", "position": [0.4, -0.25, 0.0]}])
    try:
        from bridgeact.runtime.props_state import part_frame

        D = part_frame(w, "drawer", "drawer")
        box = w.objects["drawer"].state["tray"]
        inside_pt = D @ np.array([box["x"][0] + 0.06, 0.02, 0.05, 1.0])
        assert not _one(w, "inside", what="block", container="drawer")["holds"]
        p.resetBasePositionAndOrientation(w.objects["block"].body, inside_pt[:3].tolist(), [0, 0, 0, 1],
                                          physicsClientId=w.cid)
        w.settle(0.5)
        r = _one(w, "inside", what="block", container="drawer")
        assert r["holds"] and r["value"] < box["half_y"]
    finally:
        w.close()
