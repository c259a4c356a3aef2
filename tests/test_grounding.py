"""The `rgbd` grounder (camera only) against the `oracle` (simulator labels)."""
import numpy as np
import pytest

from bridgeact.grounding.base import GROUNDERS, GroundingError, make_grounder
from bridgeact.grounding.rgbd import parse_prompt
from bridgeact.runtime.cli import GROUNDERS as CLI_GROUNDERS
from bridgeact.runtime.scenario import apply_randomization, load_scenario
from bridgeact.runtime.world import World


def _iou(a, b):
    return (a & b).sum() / max((a | b).sum(), 1)


@pytest.fixture(scope="module")
def scene(root_dir=None):
    from tests.conftest import ROOT

    scn = apply_randomization(load_scenario(ROOT / "scenarios/place_cup_on_plate.yaml"), 3)
    w = World(scn, renderer="tiny")
    yield w
    w.close()


def test_registry_matches_cli():
    make_grounder("oracle")
    assert set(GROUNDERS) == set(CLI_GROUNDERS)


def test_prompt_parsing():
    assert parse_prompt("red cup") == ("red", "cup")
    assert parse_prompt("the grey block") == ("gray", "block")
    assert parse_prompt("plate") == (None, "plate")


@pytest.mark.parametrize("oid,text", [("cup", "red cup"), ("plate", "white plate")])
def test_rgbd_region_matches_oracle(scene, oid, text):
    obs = scene.observe()
    r = make_grounder("rgbd").ground(obs, oid, text)
    o = make_grounder("oracle").ground(obs, oid, text)
    assert _iou(r.mask, o.mask) > 0.9
    assert np.linalg.norm(r.centroid - o.centroid) < 0.01


def test_rgbd_never_reads_labels(scene):
    obs = scene.observe()
    obs.seg, obs.labels = None, None  # what a real camera gives
    assert len(make_grounder("rgbd").ground(obs, "cup", "red cup").points) > 100
    with pytest.raises(GroundingError):
        make_grounder("oracle").ground(obs, "cup", "red cup")


def test_touching_objects_are_split(scene):
    from bridgeact.runtime._pb import p

    cup, plate = scene.objects["cup"], scene.objects["plate"]
    pos, _ = p.getBasePositionAndOrientation(plate.body, physicsClientId=scene.cid)
    p.resetBasePositionAndOrientation(cup.body, [pos[0], pos[1], 0.016], [0, 0, 0, 1], physicsClientId=scene.cid)
    scene.settle(0.3)
    obs = scene.observe()
    for oid, text in (("cup", "red cup"), ("plate", "white plate")):
        r = make_grounder("rgbd").ground(obs, oid, text)
        o = make_grounder("oracle").ground(obs, oid, text)
        assert _iou(r.mask, o.mask) > 0.85, oid


def test_missing_object_is_a_clear_error(scene):
    with pytest.raises(GroundingError, match="not visible"):
        make_grounder("rgbd").ground(scene.observe(), "x", "green block")


def test_rgbd_grounding_is_deterministic(scene):
    """Same frame → same region (open3d's RANSAC is seeded, not time-seeded)."""
    obs = scene.observe()
    g = make_grounder("rgbd")
    a = g.ground(obs, "plate", "white plate")
    for _ in range(3):
        b = g.ground(obs, "plate", "white plate")
        assert np.array_equal(a.mask, b.mask)


def test_support_plane_is_bit_identical():
    """A head-camera frame from close_drawer (seed 1, the arm over the drawer, 67k points) on which
    open3d's parallel RANSAC, left to stop early, returned one of two planes depending on thread
    timing (in 1 of 30 to 1 of 4 calls) — the learned runs then differed run to run (issue 6)."""
    from bridgeact.grounding.rgbd import support_plane
    from tests.conftest import ROOT

    pts = np.load(ROOT / "tests/fixtures/arm_over_drawer_points.npz")["points"].astype(np.float64)
    planes = {tuple(np.r_[n, d0]) for n, d0 in (support_plane(pts) for _ in range(200))}
    assert len(planes) == 1
    (plane,) = planes
    assert plane[2] > 0.99  # the table, normal up


def _scene(objects: list[dict]):
    from bridgeact.runtime.scenario import parse_scenario

    return parse_scenario({"version": 1, "name": "split", "instruction": "x", "scene": {
        "camera": {"position": [1.0539, 0.0179, 0.6503], "look_at": [0.5305, 0.0327, 0.0232]},
        "light": {"direction": [-0.1457, -0.7571, 0.6369], "ambient": 0.578, "diffuse": 0.388},
        "objects": objects}})


def test_an_object_seen_as_separate_walls_is_one_region_and_a_squat_bowl_is_no_cup():
    """A basket whose near and far walls are separate clusters (its floor hidden) is one region, not two
    rivals; two same-colour cups stay two (ambiguous); a bowl is no rival to "the cup" (its shape)."""
    from bridgeact.grounding.rgbd import aspect_score
    from bridgeact.grounding.verify import verify

    assert aspect_score("cup", 0.044, 0.058) < 0.1 < 0.9 < aspect_score("cup", 0.11, 0.04)
    basket = {"id": "basket", "type": "basket", "color": [0.803, 0.627, 0.142], "position": [0.2967, -0.212, 0],
              "yaw_deg": -166.66, "size": {"x": 0.1362, "y": 0.1091, "z": 0.0699, "wall": 0.006}}
    cups = [{"id": f"cup{i}", "type": "cup", "color": "yellow", "position": [0.55, y, 0]} for i, y in enumerate((0.1, 0.2))]
    bowl = {"id": "bowl", "type": "bowl", "color": "brown", "position": [0.62, -0.1, 0]}
    cup = {"id": "cup", "type": "cup", "color": "black", "position": [0.5, 0.25, 0]}
    w = World(_scene([basket, *cups]), renderer="tiny")
    try:
        obs = w.observe()
        obs.seg, obs.labels = None, None
        r = make_grounder("rgbd").ground(obs, "basket", "yellow basket")
        assert verify(r, "basket").ok and np.linalg.norm(r.centroid[:2] - [0.2967, -0.212]) < 0.02
        assert verify(make_grounder("rgbd").ground(obs, "cup0", "yellow cup"), "cup").reason == "ambiguous"
    finally:
        w.close()
    w = World(_scene([bowl, cup]), renderer="tiny")
    try:
        obs = w.observe()
        obs.seg, obs.labels = None, None
        r = make_grounder("rgbd").ground(obs, "cup", "the cup")
        assert verify(r, "cup").ok and np.linalg.norm(r.centroid[:2] - [0.5, 0.25]) < 0.03
    finally:
        w.close()
