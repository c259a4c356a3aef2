"""Flow training: loss decreases, resume, CLI, 2-process DDP with identical parameters."""
from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from bridgeact.flow.config import preset
from bridgeact.flow.dataset import write_dataset
from bridgeact.flow.synthetic import make_synthetic
from bridgeact.flow.model.checkpoint import load_checkpoint
from bridgeact.flow.model.network import FlowNet
from bridgeact.flow.train import build_config, lr_at, main, resume_path, spawn_local, train, warm_start


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _samples(n: int = 64, seed: int = 0):
    return make_synthetic(n, seed=seed, n_scene=128, n_tool=4, n_target=12)


def _condition_inputs(text_dim: int) -> tuple[torch.Tensor, ...]:
    """One synthetic clip as FlowNet.condition's inputs: scene (1, Ns, 6), queries (1, Nq, 3), roles, text."""
    s = _samples(1)[0]
    scene = torch.from_numpy(s["scene"]).float()[None]
    qq = torch.from_numpy(np.r_[s["tool"], s["target"]]).float()[None]
    rr = torch.tensor([[0] * len(s["tool"]) + [1] * len(s["target"])])
    return scene, qq, rr, torch.randn(1, text_dim)


def test_training_loss_decreases(tmp_path):
    cfg = preset("tiny").replace(train={"steps": 200, "out": str(tmp_path / "t.safetensors")})
    res = train(cfg, samples=_samples(), progress=False)
    loss = [h["loss"] for h in res["history"]]
    assert len(loss) == 200 and res["step"] == 200
    assert [h["it"] for h in res["history"][:3]] == [1, 2, 3]  # the counter does not overwrite L_step
    assert all(abs(h["loss"] - (h["diff"] + 0.5 * h["step"] + 0.5 * h["acc"])) < 1e-4 for h in res["history"][:5])
    first, last = np.mean(loss[:20]), np.mean(loss[-20:])
    assert last < 0.5 * first, (first, last)
    net, cfg2, info = load_checkpoint(cfg.train.out)
    assert info["step"] == 200 and cfg2 == cfg
    for k, v in res["net"].state_dict().items():
        assert torch.equal(net.state_dict()[k], v)


def test_resume_restores_optimizer_and_step(tmp_path):
    out = str(tmp_path / "r.safetensors")
    cfg = preset("tiny").replace(train={"steps": 6, "out": out})
    train(cfg, samples=_samples(16), progress=False)
    _, _, info = load_checkpoint(resume_path(out))
    assert info["step"] == 6 and info["optim"] is not None and len(info["optim"]["state"]) > 0
    res = train(cfg.replace(train={"steps": 9}), resume=resume_path(out), samples=_samples(16), progress=False)
    assert res["step"] == 9 and len(res["history"]) == 3


def test_lr_schedule_and_overrides():
    cfg = preset("tiny").replace(train={"lr": 1e-3, "warmup": 10, "steps": 110})
    assert lr_at(0, cfg) == pytest.approx(1e-4)
    assert lr_at(10, cfg) == pytest.approx(1e-3)
    assert lr_at(110, cfg) == pytest.approx(5e-5)
    c = build_config("tiny", ["model.fusion=early", "loss.motion_weighting=false", "train.data=synthetic:8"])
    assert c.model.fusion == "early" and c.loss.motion_weighting is False and c.train.data == "synthetic:8"


def test_cli_main_on_dataset_dir(tmp_path, capsys):
    write_dataset(_samples(12), str(tmp_path / "data"), shard_size=5)
    out = str(tmp_path / "c.safetensors")
    rc = main(["--config", "tiny", "--data", str(tmp_path / "data"), "--out", out, "--steps", "4", "--quiet"])
    assert rc == 0
    rep = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert rep["step"] == 4 and load_checkpoint(out)[2]["step"] == 4
    assert main(["--config", "tiny", "--set", "model.d_model=15", "--quiet"]) == 2  # validation error


def test_ddp_two_processes_keep_identical_parameters(tmp_path):
    cfg = preset("tiny").replace(train={"steps": 3, "batch_size": 2, "out": str(tmp_path / "ddp.safetensors"),
                                        "data": "synthetic:16", "n_scene": 64, "device": "cpu"})
    spawn_local(cfg, 2, str(tmp_path))
    s0 = torch.load(tmp_path / "rank0.pt")
    s1 = torch.load(tmp_path / "rank1.pt")
    torch.manual_seed(cfg.train.seed)
    fresh = FlowNet(cfg.model).state_dict()
    assert s0.keys() == s1.keys()
    for k in s0:
        assert torch.equal(s0[k], s1[k]), k
    assert any(not torch.equal(s0[k], fresh[k]) for k in s0)  # it trained
    l0 = json.loads((tmp_path / "rank0.json").read_text())
    l1 = json.loads((tmp_path / "rank1.json").read_text())
    assert len(l0) == len(l1) == 3 and l0 != l1  # each rank saw its own shard of the data
    assert load_checkpoint(cfg.train.out)[2]["step"] == 3


def test_op_balance_weights_equalise_ops():
    from bridgeact.flow.config import TrainConfig
    from bridgeact.flow.train_data import op_weights

    samples = [{"op": "pour"}] * 90 + [{"op": "press"}] * 10
    w = op_weights(samples, 1.0)
    share = float(w[90:].sum() / w.sum())
    assert abs(share - 0.5) < 1e-9  # balance 1: every op equally often
    assert abs(float(op_weights(samples, 0.0)[90:].sum() / 100) - 0.1) < 1e-9  # 0: uniform over clips
    half = float(op_weights(samples, 0.5)[90:].sum() / op_weights(samples, 0.5).sum())
    assert 0.1 < half < 0.5
    with pytest.raises(ValueError, match="op_balance"):
        TrainConfig(op_balance=1.5)


def _turned(deg: float, n: int = 8, T: int = 4) -> np.ndarray:
    """(n, T, 3) tool flow: points on a 4 cm circle turned about x by deg over the clip, plus a shift."""
    rng = np.random.default_rng(0)
    p = rng.normal(size=(n, 3)) * 0.04
    out = []
    for t in range(T):
        a = np.radians(deg) * t / (T - 1)
        R = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
        out.append(p @ R.T + [0.01 * t, 0, 0.02 * t])
    return np.stack(out, 1)


def test_turn_error_is_the_angle_between_predicted_and_demonstrated_turns():
    """benchmarks/flow/tool_turn.py's per-clip error: a turn the wrong way by the same amount is twice off."""
    from bridgeact.flow.dataset import rotation_deg, tool_rotation

    R_demo = tool_rotation(_turned(30.0))
    assert abs(rotation_deg(tool_rotation(_turned(30.0)) @ R_demo.T)) < 1e-6
    assert abs(rotation_deg(tool_rotation(_turned(-30.0)) @ R_demo.T) - 60.0) < 1e-6
    assert abs(rotation_deg(tool_rotation(_turned(0.0)) @ R_demo.T) - 30.0) < 1e-6


def test_turn_tool_starts_the_tool_off_turned_and_ends_as_demonstrated():
    """The tool-turn augmentation: frame 0's tool rows (and the scene points on them) turned by deg
    about the vertical, the last frame as demonstrated, the target untouched."""
    from bridgeact.flow.config import TrainConfig
    from bridgeact.flow.augment import turn_tool
    from bridgeact.flow.dataset import tool_rotation

    rng = np.random.default_rng(0)
    q0 = rng.normal(size=(12, 3)) * 0.02
    a = np.radians(np.arange(4) * 5.0)  # a demonstration turning 15° about the vertical, moving on
    flow = np.stack([q0 @ np.array([[np.cos(x), -np.sin(x), 0], [np.sin(x), np.cos(x), 0], [0, 0, 1]]).T
                     + [0.01 * t, 0, 0.02 * t] for t, x in enumerate(a)], 1).astype(np.float32)
    flow[9:] += [0.3, 0, 0]  # 3 target rows, far away
    roles = np.r_[np.zeros(9, int), np.ones(3, int)]
    scene = np.concatenate([np.r_[flow[:9, 0], flow[9:, 0], [[0, 0.5, 0]]], np.ones((13, 3))], 1).astype(np.float32)
    sc, f = turn_tool(scene, flow, roles, 30.0)
    R = tool_rotation(f[:9])
    assert abs(np.degrees(np.arctan2(R[1, 0], R[0, 0])) - (15.0 - 30.0)) < 1e-3
    assert np.allclose(f[:, -1], flow[:, -1], atol=1e-6) and np.allclose(f[9:], flow[9:])
    assert np.allclose(sc[:9, :3], f[:9, 0], atol=1e-6)  # the scene's tool points turned with the rows
    assert np.allclose(sc[9:, :3], scene[9:, :3])  # target and far points stay
    with pytest.raises(ValueError, match="turn_deg"):
        TrainConfig(turn_deg=0.0)


def test_tool_turn_and_turn_balance_weights(tmp_path):
    from bridgeact.flow.config import TrainConfig
    from bridgeact.flow.dataset import FlowDataset, tool_turn_deg
    from bridgeact.flow.train_data import turn_weights

    for deg in (0.0, 10.0, 45.0, 90.0):
        assert abs(tool_turn_deg(_turned(deg)) - deg) < 1e-6
    samples = [{"tool": np.zeros((8, 3)), "flow": np.concatenate([_turned(d), np.zeros((4, 4, 3))])}
               for d in (0.0, 30.0, 90.0)]
    w = turn_weights(samples, 1.0)  # 1 + min(turn, 60) / 30
    assert np.allclose(w.numpy(), [1.0, 2.0, 3.0])
    assert np.allclose(turn_weights(samples, 0.0).numpy(), 1.0)
    # the dataset reads the same turns from its shards
    syn = _samples(6)
    write_dataset(syn, str(tmp_path / "ds"), shard_size=4)
    ds = FlowDataset(str(tmp_path / "ds"), None)
    assert np.allclose(ds.tool_turns(), [tool_turn_deg(ds[i]["flow"][: len(ds[i]["tool"])]) for i in range(len(ds))])
    with pytest.raises(ValueError, match="turn_balance"):
        TrainConfig(turn_balance=-1.0)


def test_init_warm_start_adds_role_offset_without_changing_the_model(tmp_path):
    """--init loads a checkpoint without `role_offset` into a model with it: the new layer is
    zero-initialised, so before any step the condition C is the old model's exactly."""
    from bridgeact.flow.model.network import role_offsets

    q = torch.tensor([[[0.0, 0, 0], [2, 0, 0], [1, 1, 1], [1, 3, 1]]])
    roles = torch.tensor([[0, 0, 1, 1]])
    assert torch.allclose(role_offsets(q, roles), torch.tensor([[[-1.0, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0]]]))
    out = str(tmp_path / "a.safetensors")
    cfg = preset("tiny").replace(train={"steps": 3, "out": out})
    train(cfg, samples=_samples(8), progress=False)
    old, _, _ = load_checkpoint(out)
    cfg2 = cfg.replace(model={"role_offset": True})
    new = FlowNet(cfg2.model)
    assert warm_start(new, out) == ["offset_embed.weight", "offset_embed.bias"]
    new.eval()
    assert float(new.offset_embed.weight.detach().abs().sum()) == 0.0
    scene, qq, rr, text = _condition_inputs(cfg.model.text_dim)
    with torch.no_grad():
        assert torch.equal(old.condition(scene, qq, rr, text), new.condition(scene, qq, rr, text))
    res = train(cfg2.replace(train={"steps": 5, "out": str(tmp_path / "b.safetensors")}), samples=_samples(8),
                progress=False, init=out)
    assert float(res["net"].offset_embed.weight.detach().abs().sum()) > 0  # it trains


def test_drop_clips_by_op_and_episode(tmp_path):
    from bridgeact.flow.config import TrainConfig
    from bridgeact.flow.dataset import FlowDataset
    from bridgeact.flow.train_data import drop_clips

    syn = _samples(8)
    for i, s in enumerate(syn):
        s["op"], s["episode"] = ("press", "pickup")[i % 2], f"ep{i}_{('ego', 'static')[i // 4]}"
    kept, n = drop_clips(syn, "^press:.*_ego")
    assert n == 2 and all(not (s["op"] == "press" and s["episode"].endswith("_ego")) for s in kept)
    write_dataset(syn, str(tmp_path / "ds"), shard_size=3)
    ds = FlowDataset(str(tmp_path / "ds"), None)
    sub, n = drop_clips(ds, "^press:.*_ego")
    assert n == 2 and len(sub) == len(ds) - 2 and len(ds) == 8  # the dataset itself is unchanged
    assert sorted(sub[i]["episode"] for i in range(len(sub))) == sorted(s["episode"] for s in kept)
    with pytest.raises(ValueError, match="drop_clips"):
        TrainConfig(drop_clips="press:(")


def test_boost_clips_weights_matching_episodes(tmp_path):
    from bridgeact.flow.config import TrainConfig
    from bridgeact.flow.dataset import FlowDataset
    from bridgeact.flow.train_data import boost_weights

    syn = _samples(6)
    for i, s in enumerate(syn):
        s["op"], s["episode"] = ("cut", "press")[i % 2], f"{('cut', 'press')[i % 2]}_{5000 if i < 3 else 800}_{i}"
    want = [4.0 if s["op"] == "cut" and "_5000_" in s["episode"] else 1.0 for s in syn]
    assert boost_weights(syn, "^cut:cut_5000_", 4.0).tolist() == want == [4.0, 1.0, 4.0, 1.0, 1.0, 1.0]
    write_dataset(syn, str(tmp_path / "ds"), shard_size=4)
    ds = FlowDataset(str(tmp_path / "ds"), None)
    got = {ds[i]["episode"]: w for i, w in enumerate(boost_weights(ds, "^cut:cut_5000_", 4.0).tolist())}
    assert got == {s["episode"]: w for s, w in zip(syn, want)}
    with pytest.raises(ValueError, match="boost"):
        TrainConfig(boost=0.0)
    with pytest.raises(ValueError, match="boost_clips"):
        TrainConfig(boost_clips="cut:(")


def _pour_clip(deg: float, toward: bool) -> dict:
    """A cup (8 points) turned `deg` about x — tipping its top toward +y (`toward`) or −y — with the target
    (4 points) 20 cm along +y."""
    rng = np.random.default_rng(3)
    cup = rng.uniform(-0.03, 0.03, (8, 3)) + [0.5, 0.0, 0.15]
    c = cup.mean(0)
    frames = []
    for t in range(4):
        a = np.radians(deg) * t / 3 * (-1.0 if toward else 1.0)  # about +x, negative: the top goes to +y
        R = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
        frames.append((cup - c) @ R.T + c)
    target = np.tile(np.array([0.5, 0.2, 0.02]) + rng.uniform(-0.04, 0.04, (4, 3)), (4, 1, 1)).transpose(1, 0, 2)
    flow = np.concatenate([np.stack(frames, 1), target]).astype(np.float32)
    return {"op": "pour", "tool": cup.astype(np.float32), "target": target[:, 0], "flow": flow}


def test_pour_clips_turning_back_are_found_and_dropped(tmp_path):
    from bridgeact.flow.config import TrainConfig
    from bridgeact.flow.data.phases import dataset_return_clips, pour_turns_back
    from bridgeact.flow.train_data import drop_return

    on, back, still = _pour_clip(30.0, True), _pour_clip(30.0, False), _pour_clip(2.0, False)
    assert not pour_turns_back(on["flow"][:8], on["flow"][8:, 0])  # tipping the opening toward the target
    assert pour_turns_back(back["flow"][:8], back["flow"][8:, 0])  # turning back upright
    assert not pour_turns_back(still["flow"][:8], still["flow"][8:, 0])  # < 5°: no turn to speak of
    other = dict(back, op="place")  # the same motion in another op is kept
    samples = [on, back, still, other]
    assert dataset_return_clips(samples).tolist() == [False, True, False, False]
    kept, n = drop_return(samples, ["pour"])
    assert n == 1 and [id(s) for s in kept] == [id(on), id(still), id(other)]
    with pytest.raises(ValueError, match="drop_return_ops"):
        TrainConfig(drop_return_ops="pour,press")



def test_cross_role_sees_the_other_role_and_warm_starts_with_a_faster_new_layer(tmp_path):
    """`cross_role`: a query's condition changes when the other role's queries move, not when its own
    role's far queries do (beyond what the rest of C sees); translating everything changes nothing it
    adds; a warm start computes the old C; the new layer trains at lr × new_lr_mult and a resume
    rebuilds the same optimiser groups."""
    from bridgeact.flow.model.network import CrossRole

    cfg = preset("tiny").replace(model={"cross_role": True})
    torch.manual_seed(0)
    cross = CrossRole(cfg.model)
    torch.nn.init.normal_(cross.out.weight, std=0.1)  # as if trained
    c = torch.randn(1, 6, cfg.model.d_cond)
    q = torch.randn(1, 6, 3) * 0.1
    roles = torch.tensor([[0, 0, 0, 1, 1, 1]])
    base = cross(c, q, roles)
    moved = q.clone()
    moved[0, 3:] += torch.tensor([0.04, 0.0, 0.0])  # the target's queries move 4 cm
    assert (cross(c, moved, roles)[0, :3] - base[0, :3]).abs().max() > 1e-4  # the tool's C follows
    assert torch.allclose(cross(c, q + 0.3, roles), base, atol=1e-5)  # relative positions only
    alone = cross(c, q, torch.zeros_like(roles))  # one role only: nothing added
    assert torch.equal(alone, c)

    out = str(tmp_path / "a.safetensors")
    tiny = preset("tiny").replace(train={"steps": 3, "out": out})
    train(tiny, samples=_samples(8), progress=False)
    old, _, _ = load_checkpoint(out)
    new = FlowNet(cfg.model)
    names = warm_start(new, out)
    assert names and all(n.startswith("cross.") for n in names)
    scene, qq, rr, text = _condition_inputs(cfg.model.text_dim)
    new.eval()
    with torch.no_grad():
        assert torch.equal(old.condition(scene, qq, rr, text), new.condition(scene, qq, rr, text))
    out2 = str(tmp_path / "b.safetensors")
    cfg2 = cfg.replace(train={"steps": 4, "out": out2, "new_lr_mult": 10.0, "warmup": 0})
    res = train(cfg2, samples=_samples(8), progress=False, init=out)
    assert float(res["net"].cross.out.weight.detach().abs().sum()) > 0  # it trains
    _, _, info = load_checkpoint(resume_path(out2))
    groups = info["optim"]["param_groups"]
    assert [g["lr_mult"] for g in groups] == [1.0, 10.0] and groups[1]["lr"] == pytest.approx(10 * groups[0]["lr"])
    res = train(cfg2.replace(train={"steps": 6}), resume=resume_path(out2), samples=_samples(8), progress=False)
    assert res["step"] == 6
    with pytest.raises(ValueError, match="`new_lr_mult` must be > 0"):
        cfg.replace(train={"new_lr_mult": 0.0})
