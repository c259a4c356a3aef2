"""`per_op`: a flow predictor per op — routing, lazy members, options, the shipped routes, CLI checks."""
import numpy as np
import pytest
import torch

from bridgeact.flow.base import SHIPPED_CHECKPOINT, FlowQuery, flow_option_names, make_flow
from bridgeact.flow.config import preset
from bridgeact.flow.model.checkpoint import save_checkpoint
from bridgeact.flow.model.network import FlowNet
from bridgeact.flow.per_op import SHIPPED_ROUTES, PerOpFlow


def _query(op: str) -> FlowQuery:
    rng = np.random.default_rng(0)
    tool = rng.normal([0.5, -0.1, 0.2], 0.01, (24, 3))
    target = rng.normal([0.55, 0.1, 0.04], 0.02, (8, 3))
    scene = np.concatenate([rng.normal(0.5, 0.2, (128, 3)), rng.random((128, 3))], axis=1)
    return FlowQuery(scene=scene, tool=tool, target=target, text=f"{op}: tool = hand, target = x", op=op)


@pytest.fixture
def tiny_ckpt(tmp_path):
    torch.manual_seed(0)
    cfg = preset("tiny")
    path = tmp_path / "tiny.safetensors"
    save_checkpoint(str(path), FlowNet(cfg.model).eval(), cfg, step=1)
    return str(path)


def test_routes_by_op_and_builds_members_lazily(tiny_ckpt):
    f = make_flow(f"per_op:default={tiny_ckpt},cut=keypoint")
    assert isinstance(f, PerOpFlow) and list(f._members) == [tiny_ckpt]  # only the default is built up front
    q = _query("cut")
    np.testing.assert_array_equal(f.predict(q, seed=1), make_flow("keypoint").predict(q, seed=1))
    assert f.for_op("cut").name == "keypoint" and f.for_op("pour").name == "diffusion"
    p = _query("pour")
    assert not np.allclose(f.predict(p, seed=1), make_flow("keypoint").predict(p, seed=1))
    np.testing.assert_array_equal(f.predict(p, seed=1), make_flow(tiny_ckpt).predict(p, seed=1))
    f.num_threads = 1  # the runtime's one torch thread reaches every member, built or not yet
    assert f.for_op("pour").num_threads == 1


def test_member_options_reach_every_member(tiny_ckpt):
    f = PerOpFlow(tiny_ckpt, _member_options={"n_samples": 3}, cut=tiny_ckpt)
    assert f.for_op("cut").n_samples == 3 and f.for_op("open").n_samples == 3


def test_bad_routes_are_named():
    with pytest.raises(ValueError, match="`cutt` is not an op"):
        make_flow("per_op:cutt=keypoint")
    with pytest.raises(ValueError, match="does not exist"):
        make_flow("per_op:cut=nope.safetensors")
    assert {"default", "cut", "hang_on"} <= set(flow_option_names("per_op"))
    assert "_member_options" not in flow_option_names("per_op")


def test_shipped_flow_is_the_general_model_with_the_guided_cut_model_and_the_hang_on_specialist():
    f = make_flow("diffusion")
    assert isinstance(f, PerOpFlow)
    assert f.spec_for("pour") == str(SHIPPED_CHECKPOINT) and f.spec_for("cut") == str(SHIPPED_ROUTES["cut"])
    cut = f.for_op("cut")
    assert cut.guidance == pytest.approx(1.4) and cut.n_samples == 8 and cut.guidance_ops == ("cut",)
    assert f.for_op("place").guidance == 1.0 and f.for_op("place").aggregate == "mean"
    assert f.spec_for("hang_on") == str(SHIPPED_ROUTES["hang_on"])
    hang = f.for_op("hang_on")
    assert hang.aggregate == "medoid" and hang.n_samples == 4 and hang.guidance == 1.0
    assert make_flow("diffusion:aggregate=mean").for_op("hang_on").aggregate == "mean"  # options reach every member
    assert make_flow("diffusion:n_samples=2").for_op("cut").n_samples == 2
    assert type(make_flow(str(SHIPPED_CHECKPOINT))).__name__ == "DiffusionFlow"  # a path is that one model


def test_cli_checks_per_op_routes():
    from bridgeact.runtime.cli import BadInput, _flow_name
    from bridgeact.runtime.regress import label

    assert _flow_name("per_op:cut=keypoint") == "per_op"
    with pytest.raises(BadInput, match="no option `cutt`"):
        _flow_name("per_op:cutt=keypoint")
    with pytest.raises(BadInput, match="route cut=nope.safetensors"):
        _flow_name("per_op:cut=nope.safetensors")
    cfg = {"policy": "affordance", "flow": "per_op:cut=flow/weights/cut_guided.safetensors,default=keypoint"}
    assert label(cfg) == "policy=affordance flow=per_op:cut=cut_guided.safetensors,default=keypoint"


def test_routes_take_options_of_their_own(tiny_ckpt):
    from bridgeact.flow.base import parse_route

    assert parse_route(f"{tiny_ckpt}@n_samples=3@guidance=1.2") == (tiny_ckpt, {"n_samples": 3, "guidance": 1.2})
    assert parse_route("keypoint") == ("keypoint", {})
    f = make_flow(f"per_op:default={tiny_ckpt},cut={tiny_ckpt}@n_samples=3@guidance=1.2")
    cut, pour = f.for_op("cut"), f.for_op("pour")
    assert cut is not pour and (cut.n_samples, cut.guidance) == (3, 1.2)
    assert (pour.n_samples, pour.guidance) == (make_flow(tiny_ckpt).n_samples, 1.0)  # the default's own config
    # a route's own options win over those given to every member
    g = PerOpFlow(tiny_ckpt, _member_options={"n_samples": 5}, cut=f"{tiny_ckpt}@n_samples=2")
    assert g.for_op("cut").n_samples == 2 and g.for_op("open").n_samples == 5
    with pytest.raises(ValueError, match="has no option `guidanse`"):
        make_flow(f"per_op:cut={tiny_ckpt}@guidanse=2")


def test_cli_checks_route_options(tiny_ckpt):
    from bridgeact.runtime.cli import BadInput, _flow_name
    from bridgeact.runtime.regress import label

    assert _flow_name(f"per_op:cut={tiny_ckpt}@guidance=1.2") == "per_op"
    with pytest.raises(BadInput, match="route cut=.*has no option `guidanse`"):
        _flow_name(f"per_op:cut={tiny_ckpt}@guidanse=1.2")
    with pytest.raises(BadInput, match="must be key=value"):
        _flow_name(f"per_op:cut={tiny_ckpt}@1.2")
    with pytest.raises(BadInput, match="checkpoint nope.safetensors does not exist"):
        _flow_name("per_op:cut=nope.safetensors@guidance=1.2")
    cfg = {"policy": "affordance", "flow": f"per_op:cut={tiny_ckpt}@guidance=1.2"}
    assert label(cfg) == "policy=affordance flow=per_op:cut=tiny.safetensors@guidance=1.2"
