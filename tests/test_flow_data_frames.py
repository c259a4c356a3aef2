"""The flow model's training data and its target frame: dataset round trip, the target-centred network
inputs, target axes, target dropout with guidance, target shift (flow/dataset.py, flow/model/)."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from bridgeact.flow.config import ModelConfig
from bridgeact.flow.dataset import FlowDataset, TrainView, check_sample, collate, write_dataset
from bridgeact.flow.model.network import FlowNet
from bridgeact.flow.model.predictor import DiffusionFlow
from bridgeact.flow.synthetic import make_synthetic
from tests.test_flow_model import _query, tiny

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_dataset_round_trip_and_view(tmp_path):
    samples = make_synthetic(10, seed=1, n_scene=64, n_tool=4, n_target=6)
    for s in samples:
        check_sample(s)
    man = write_dataset(samples, str(tmp_path), shard_size=4)
    assert man["n"] == 10 and len(man["shards"]) == 3
    assert sorted(sum(man["split"].values(), [])) == list(range(10))
    ds = FlowDataset(str(tmp_path), split=None)
    assert len(ds) == 10
    for i in (0, 5, 9):
        got, ref = ds[i], samples[i]
        for k in ("scene", "tool", "target", "flow"):
            assert np.array_equal(got[k], ref[k])
        assert got["text"] == ref["text"] and got["object_instance"] == ref["object_instance"]
    tr = {samples[i]["object_instance"] for i in man["split"]["train"]}
    te = {samples[i]["object_instance"] for i in man["split"]["test"]}
    assert not tr & te
    bad = dict(samples[0], flow=samples[0]["flow"] + 1)
    with pytest.raises(ValueError, match="flow"):
        check_sample(bad)
    batch = collate([TrainView(ds, 32, 8, 0.05)[i] for i in range(3)])
    assert batch["scene"].shape == (3, 32, 6) and batch["x0"].shape == (3, 8, 3, 3)
    assert torch.allclose(batch["queries"].mean(1), torch.zeros(3, 3), atol=1e-5)


def test_target_frame_centres_the_network_inputs_on_the_target_queries():
    """model.frame = "target": training views and the predictor put the origin at the target queries'
    centroid (so a tool query's input is its offset from the target); without a target role, or with
    frame "queries", at all queries' centroid."""
    from bridgeact.flow.dataset import local_frame

    q = np.array([[0.0, 0, 0], [0.2, 0, 0], [1.0, 1.0, 0.0], [1.0, 0.0, 0.0]], np.float32)
    roles = np.array([0, 0, 1, 1])
    assert np.allclose(local_frame(q, roles, "target"), [1.0, 0.5, 0.0])
    assert np.allclose(local_frame(q, roles, "queries"), q.mean(0))
    assert np.allclose(local_frame(q, np.zeros(4, int), "target"), q.mean(0))  # no target: all queries
    with pytest.raises(ValueError, match="`frame` must be 'queries' or 'target'"):
        ModelConfig(frame="tool")

    rng = np.random.default_rng(0)
    tool0, target0 = rng.normal(0, 0.02, (6, 3)), rng.normal(0, 0.02, (2, 3)) + [0.3, 0, 0]
    flow = np.repeat(np.concatenate([tool0, target0])[:, None], 4, 1).astype(np.float32)
    s = {"scene": rng.normal(0, 0.1, (20, 6)).astype(np.float32), "tool": tool0.astype(np.float32),
         "target": target0.astype(np.float32), "flow": flow, "text": "cut it"}
    item = TrainView([s], 20, 8, 0.05, frame="target")[0]
    assert torch.allclose(item["queries"][item["roles"] == 1].mean(0), torch.zeros(3), atol=1e-6)

    cfg = tiny()
    cfg = cfg.replace(model={"frame": "target"})
    pred = DiffusionFlow(net=FlowNet(cfg.model).eval(), cfg=cfg)
    qry = _query()
    _, qin, rin, _ = pred._inputs(qry, 0)
    assert torch.allclose(qin[0][rin[0] == 1].mean(0), torch.zeros(3), atol=1e-6)
    assert np.allclose(qin[0, 0].numpy(), qry.tool[0] - qry.target.mean(0), atol=1e-6)


def test_target_axes_make_the_prediction_turn_with_the_layout():
    """model.axes = "target": the network's x runs along the target queries' principal horizontal axis
    (pointing away from the tool), so a whole layout turned about the vertical gives the same network
    inputs and a prediction turned with it; training views use the same axes."""
    from bridgeact.flow.base import FlowQuery
    from bridgeact.flow.dataset import local_axes

    q = np.array([[0.0, -0.2, 0], [0.0, -0.18, 0], [0.3, -0.1, 0.1], [0.3, 0.1, 0.1]], np.float32)
    roles = np.array([0, 0, 1, 1])
    R = local_axes(q, roles, "target")
    assert np.allclose(R @ [0, 1.0, 0], [1.0, 0, 0], atol=1e-6)  # the target's spread, +y here, away from the tool
    assert np.allclose(local_axes(q, roles, "world"), np.eye(3)) and np.allclose(local_axes(q, np.zeros(4), "target"), np.eye(3))
    with pytest.raises(ValueError, match="`axes` must be 'world' or 'target'"):
        ModelConfig(axes="tool")

    cfg = tiny().replace(model={"axes": "target"})
    torch.manual_seed(0)
    pred = DiffusionFlow(net=FlowNet(cfg.model).eval(), cfg=cfg)
    qry = _query()
    a = np.radians(40.0)
    Rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]], np.float32)
    turned = FlowQuery(scene=np.concatenate([qry.scene[:, :3] @ Rz.T, qry.scene[:, 3:]], 1), tool=qry.tool @ Rz.T,
                       target=qry.target @ Rz.T, text=qry.text, op=qry.op)
    f, g = pred.predict(qry, seed=1), pred.predict(turned, seed=1)
    assert np.abs(f).max() > 0 and np.allclose(g, f @ Rz.T, atol=1e-4)
    pw = DiffusionFlow(net=pred.net, cfg=tiny())  # world axes: not equivariant
    assert not np.allclose(pw.predict(turned, seed=1), pw.predict(qry, seed=1) @ Rz.T, atol=1e-4)
    flow = np.repeat(q[:, None], 4, 1).copy()
    flow[:2, 1:] += np.array([0.0, 0.01, 0.0])  # the tool moves +y, along the target: local +x
    item = TrainView([{"scene": np.zeros((8, 6), np.float32), "tool": q[:2], "target": q[2:], "flow": flow,
                       "text": "t"}], 8, 4, 0.05, axes="target")[0]
    x0 = item["x0"][item["roles"] == 0][:, 0]
    assert torch.allclose(x0, torch.tensor([0.2, 0.0, 0.0]).expand_as(x0), atol=1e-5)


def test_target_dropout_and_guidance():
    """train.drop_target_p shows a clip as tool rows only, without the scene points by the target;
    guidance w = 1 is the plain model, w ≠ 1 changes the tool rows only (ε_u + w (ε_c − ε_u))."""
    from bridgeact.flow.augment import without_target

    rng = np.random.default_rng(0)
    tool0, target0 = rng.normal(0, 0.01, (6, 3)), rng.normal(0, 0.01, (4, 3)) + [0.3, 0, 0]
    scene = np.zeros((40, 6), np.float32)
    scene[:20, :3] = target0[rng.integers(0, 4, 20)] + rng.normal(0, 0.003, (20, 3))  # on the target
    scene[20:, :3] = rng.uniform(-0.5, 0.5, (20, 3)) + [0, 0.6, 0]  # far from both
    assert len(without_target(scene, tool0, target0)) == 20
    flow = np.repeat(np.concatenate([tool0, target0])[:, None], 4, 1).astype(np.float32)
    s = {"scene": scene, "tool": tool0.astype(np.float32), "target": target0.astype(np.float32), "flow": flow,
         "text": "cut it"}
    item = TrainView([s], 16, 8, 0.05, drop_target_p=1.0)[0]
    assert (item["roles"] == 0).all()
    centre = tool0.mean(0)  # the frame of a tool-only view
    pts = item["scene"][:, :3].numpy() + centre
    assert np.linalg.norm(pts[:, None] - target0[None], axis=2).min() > 0.02
    assert (TrainView([s], 16, 8, 0.05)[0]["roles"] == 1).any()
    s_cut = dict(s, op="cut")  # drop_target_ops: only the named ops' clips lose their target
    assert (TrainView([s_cut], 16, 8, 0.05, drop_target_p=1.0, drop_target_ops=("pour",))[0]["roles"] == 1).any()
    assert (TrainView([s_cut], 16, 8, 0.05, drop_target_p=1.0, drop_target_ops=("cut",))[0]["roles"] == 0).all()
    with pytest.raises(ValueError, match="`drop_target_p` must be in"):
        tiny().replace(train={"drop_target_p": 1.0})

    torch.manual_seed(0)
    cfg = tiny()
    net = FlowNet(cfg.model).eval()
    q = _query()
    nt = len(q.tool)
    plain = DiffusionFlow(net=net, cfg=cfg).predict(q, seed=2)
    assert np.array_equal(DiffusionFlow(net=net, cfg=cfg, guidance=1.0).predict(q, seed=2), plain)
    guided = DiffusionFlow(net=net, cfg=cfg, guidance=3.0).predict(q, seed=2)
    assert np.allclose(guided[nt:], plain[nt:], atol=1e-6) and not np.allclose(guided[:nt], plain[:nt])
    other = "cut" if q.op != "cut" else "pour"  # guidance limited to another op: this query is plain
    assert np.array_equal(DiffusionFlow(net=net, cfg=cfg, guidance=3.0, guidance_ops=other).predict(q, seed=2), plain)
    assert np.array_equal(DiffusionFlow(net=net, cfg=cfg, guidance=3.0, guidance_ops=f"{other}+{q.op}").predict(q, seed=2),
                          guided)
    with pytest.raises(ValueError, match="`guidance` must be >= 0"):
        DiffusionFlow(net=net, cfg=cfg, guidance=-1.0)


def test_target_shift_moves_the_target_and_bends_the_tool_to_follow():
    """shift_target: target rows and the scene points by the target move by δ, points by the tool stay,
    the tool's first frame stays and its last gains δ; TrainView applies it only to the named ops'
    clips whose tool ends by the target."""
    from bridgeact.flow.augment import shift_target

    T = 4
    tool0 = np.array([[0.0, 0, 0.1], [0.01, 0, 0.1]], np.float32)
    target0 = np.array([[0.05, 0, 0.05], [0.06, 0, 0.05]], np.float32)
    steps = np.linspace(0, 1, T)[None, :, None]
    flow = np.concatenate([tool0[:, None] + steps * np.array([0.05, 0, -0.05]), np.repeat(target0[:, None], T, 1)])
    roles = np.array([0, 0, 1, 1])
    scene = np.zeros((3, 6), np.float32)
    scene[0, :3], scene[1, :3], scene[2, :3] = [0.055, 0.005, 0.05], [0.0, 0.005, 0.1], [0.5, 0.5, 0.0]
    delta = np.array([0.0, 0.02, 0.0])
    sc, fl = shift_target(scene, tool0, flow, roles, delta)
    assert np.allclose(fl[2:], flow[2:] + delta)
    assert np.allclose(fl[:2, 0], flow[:2, 0]) and np.allclose(fl[:2, -1], flow[:2, -1] + delta)
    assert np.allclose(sc[0, :3], scene[0, :3] + delta)  # by the target
    assert np.allclose(sc[1:], scene[1:])  # by the tool; far away
    assert np.allclose(flow[2:, 0], target0)  # the input is not modified

    s = {"scene": scene, "tool": tool0, "target": target0, "flow": flow.astype(np.float32), "text": "cut it", "op": "cut"}
    far = flow.astype(np.float32).copy()
    far[2:] += np.array([0.2, 0, 0], np.float32)  # the tool ends 20 cm from the target: not its last approach
    s_far = dict(s, flow=far, target=far[2:, 0].copy())

    def moved(sample: dict, **kw) -> bool:
        plain = TrainView([sample], 3, 4, 0.05)[0]["x0"].numpy()
        return not np.allclose(TrainView([sample], 3, 4, 0.05, shift_p=1.0, **kw)[0]["x0"].numpy(), plain)

    assert moved(s, shift_ops=["cut"])
    assert not moved(s, shift_ops=["pour"])
    assert not moved(s_far, shift_ops=["cut"])
