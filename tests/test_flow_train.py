"""Flow training: loss decreases, resume, CLI, 2-process DDP with identical parameters."""
from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from flow.config import preset
from flow.dataset import make_synthetic, write_dataset
from flow.model.checkpoint import load_checkpoint
from flow.model.network import FlowNet
from flow.train import build_config, lr_at, main, resume_path, spawn_local, train


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _samples(n: int = 64, seed: int = 0):
    return make_synthetic(n, seed=seed, n_scene=128, n_tool=4, n_target=12)


def test_training_loss_decreases(tmp_path):
    cfg = preset("tiny").replace(train={"steps": 200, "out": str(tmp_path / "t.safetensors")})
    res = train(cfg, samples=_samples(), progress=False)
    loss = [h["loss"] for h in res["history"]]
    assert len(loss) == 200 and res["step"] == 200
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
    from flow.config import TrainConfig
    from flow.train import op_weights

    samples = [{"op": "pour"}] * 90 + [{"op": "press"}] * 10
    w = op_weights(samples, 1.0)
    share = float(w[90:].sum() / w.sum())
    assert abs(share - 0.5) < 1e-9  # balance 1: every op equally often
    assert abs(float(op_weights(samples, 0.0)[90:].sum() / 100) - 0.1) < 1e-9  # 0: uniform over clips
    half = float(op_weights(samples, 0.5)[90:].sum() / op_weights(samples, 0.5).sum())
    assert 0.1 < half < 0.5
    with pytest.raises(ValueError, match="op_balance"):
        TrainConfig(op_balance=1.5)
