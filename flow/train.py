"""Training of the flow diffusion model: `train(cfg)` and `main(argv)`.

Single process:   python -m bridgeact.flow.train --config small --data DIR --out runs/flow.safetensors
Data-parallel:    torchrun --nproc_per_node 2 -m bridgeact.flow.train --config default --data DIR --out CKPT
                  (DDP; gloo on CPU, nccl on GPU; DistributedSampler; rank 0 writes checkpoints)
Resume:           --resume CKPT  (a `.resume.safetensors` also restores AdamW state)
Warm start:       --init CKPT    (weights only; modules the config adds keep their (zero) init)
`--data synthetic:N` trains on `make_synthetic(N)` (quick checks).
"""
from __future__ import annotations

import json
import math
import os
import sys
import time
from typing import Any, Callable, Sequence

import torch
import torch.distributed as dist
from torch.utils.data import DataLoader, DistributedSampler

from bridgeact.flow.config import PRESETS, FlowConfig, preset, split_ops
from bridgeact.flow.dataset import TrainView, collate
from bridgeact.flow.diffusion import Diffusion
from bridgeact.flow.losses import total_loss
from bridgeact.flow.model.checkpoint import load_checkpoint, save_checkpoint
from bridgeact.flow.model.network import FlowNet, n_params
from bridgeact.flow.text import make_text_encoder
from bridgeact.flow.train_data import make_sampler, training_samples


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    return torch.device(name)


def lr_at(step: int, cfg: FlowConfig) -> float:
    """Linear warm-up then cosine decay to 5 % of the base LR."""
    t = cfg.train
    if step < t.warmup:
        return t.lr * (step + 1) / t.warmup
    p = min(1.0, (step - t.warmup) / max(1, t.steps - t.warmup))
    return t.lr * (0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * p)))


def warm_start(net: torch.nn.Module, path: str) -> list[str]:
    """Load a checkpoint's weights into `net`, which may have more modules (→ their names, kept as
    initialised); a weight `net` lacks, or one of another shape, is an error."""
    inet, _, _ = load_checkpoint(path)
    missing, unexpected = net.load_state_dict(inet.state_dict(), strict=False)
    if unexpected:
        raise ValueError(f"--init {path}: weights the model does not have: {', '.join(unexpected)}")
    return list(missing)


def param_groups(net: torch.nn.Module, new: Sequence[str], new_lr_mult: float) -> list[dict[str, Any]]:
    """AdamW groups: the warm-started weights at lr, the `new` ones (names from `warm_start`) at
    lr × new_lr_mult (group key "lr_mult", read by the schedule)."""
    new_set = set(new)
    old = [p for n, p in net.named_parameters() if n not in new_set]
    fresh = [p for n, p in net.named_parameters() if n in new_set]
    groups: list[dict[str, Any]] = [{"params": old, "lr_mult": 1.0}]
    if fresh:
        groups.append({"params": fresh, "lr_mult": float(new_lr_mult)})
    return groups


def resume_path(out: str) -> str:
    return (out[: -len(".safetensors")] if out.endswith(".safetensors") else out) + ".resume.safetensors"


def compute_losses(net: torch.nn.Module, diffusion: Diffusion, cfg: FlowConfig, batch: dict[str, Any],
                   text: torch.Tensor, gen: torch.Generator) -> dict[str, torch.Tensor]:
    """One DDPM training evaluation: sample k, ε; predict ε̂; recover x̂_0; all losses."""
    x0 = batch["x0"]  # (B, Nq, m, 3)
    b, dev = x0.shape[0], x0.device
    k = torch.randint(0, diffusion.n_steps, (b,), generator=gen).to(dev)
    eps = torch.randn(x0.shape, generator=gen).to(dev)
    xk = diffusion.q_sample(x0, k, eps)
    eps_hat = net(batch["scene"], batch["queries"], batch["roles"], text, xk, k)
    x0_hat = diffusion.x0_from_eps(xk, k, eps_hat)
    alpha = diffusion.min_snr_weight(k, cfg.loss.min_snr_gamma)
    return total_loss(cfg.loss, eps, eps_hat, x0, x0_hat, alpha, diffusion.snr(k), cfg.diffusion.disp_scale,
                      batch["roles"])


def optimizer_step(opt: torch.optim.Optimizer, loss: torch.Tensor, params, grad_clip: float) -> None:
    """Backward, optional global-norm clipping, step (shared by the model and the CVAE baseline)."""
    opt.zero_grad(set_to_none=True)
    loss.backward()
    if grad_clip > 0:
        torch.nn.utils.clip_grad_norm_(params, grad_clip)
    opt.step()


def _distributed(tc: Any) -> tuple[int, int, torch.device]:
    """(world size, rank, device); joins the process group when launched by torchrun (WORLD_SIZE > 1)."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    device = resolve_device(tc.device)
    if world > 1:
        if device.type == "cuda":
            device = torch.device("cuda", int(os.environ.get("LOCAL_RANK", "0")))
            torch.cuda.set_device(device)
        if not dist.is_initialized():
            dist.init_process_group("nccl" if device.type == "cuda" else "gloo")
    return world, dist.get_rank() if world > 1 else 0, device


def _net_and_optimizer(cfg: FlowConfig, device: torch.device, init: str | None, resume: str | None,
                       say: Callable[[str], None]) -> tuple[FlowNet, torch.optim.Optimizer, int, dict[str, str]]:
    """The seeded net (warm-started from `init`, or resumed with its AdamW state from `resume`), its optimiser,
    the step it starts at and the checkpoint metadata that lets a resume rebuild the same optimiser groups."""
    tc = cfg.train
    torch.manual_seed(tc.seed)  # identical init on every rank (DDP also broadcasts rank 0's)
    net = FlowNet(cfg.model).to(device)
    missing: list[str] = []  # modules a warm start added: trained at lr × new_lr_mult
    if init:  # warm start: weights only (new modules keep their init), fresh optimizer and schedule
        missing = warm_start(net, init)
        if missing:
            say(f"--init: new (initialised here) {', '.join(missing)}")
    info = None
    if resume:
        rnet, rcfg, info = load_checkpoint(resume)
        net.load_state_dict(rnet.state_dict())
        missing = json.loads(info["meta"].get("new_params", "[]"))  # the run's warm-start modules, if any
    opt = torch.optim.AdamW(param_groups(net, missing, tc.new_lr_mult), lr=tc.lr, weight_decay=tc.weight_decay)
    step = 0
    if info is not None:
        if info["optim"] is not None:
            opt.load_state_dict(info["optim"])
        step = info["step"]
    return net, opt, step, {"new_params": json.dumps(missing)}


def _train_view(cfg: FlowConfig, samples: Any, rank: int, step: int) -> TrainView:
    tc = cfg.train
    return TrainView(samples, tc.n_scene, tc.n_query, cfg.diffusion.disp_scale, seed=tc.seed + 7919 * rank + step,
                     shift_ops=[o for o in tc.shift_ops.split(",") if o], shift_m=tc.shift_m, shift_p=tc.shift_p,
                     shift_near=tc.shift_near, frame=cfg.model.frame, drop_target_p=tc.drop_target_p,
                     drop_target_ops=split_ops(tc.drop_target_ops), turn_ops=split_ops(tc.turn_ops),
                     turn_deg=tc.turn_deg, turn_p=tc.turn_p, turn_near=tc.turn_near,
                     axes=cfg.model.axes)


def train(cfg: FlowConfig, resume: str | None = None, samples: Any = None, progress: bool = True,
          callback: Callable[[int, torch.nn.Module], None] | None = None, init: str | None = None) -> dict[str, Any]:
    """Train per `cfg` (data from `samples` or cfg.train.data); returns history and the net.

    Distributed when launched by torchrun (WORLD_SIZE > 1 in the environment).
    `callback(step, net)` runs on rank 0 after every optimiser step (e.g. validation,
    `flow.model.evaluate.ValCallback`); it must leave the net in train mode.
    """
    tc = cfg.train
    world, rank, device = _distributed(tc)

    def say(msg: str) -> None:
        if rank == 0 and progress:
            print(f"[flow.train] {msg}", file=sys.stderr)

    net, opt, step, new_meta = _net_and_optimizer(cfg, device, init, resume, say)
    diffusion = Diffusion(cfg.diffusion)
    text_enc = make_text_encoder(cfg.model.text_encoder, cfg.model.text_dim, cfg.model.text_path)
    samples = training_samples(cfg, samples, say)
    view = _train_view(cfg, samples, rank, step)
    sampler = make_sampler(tc, view, samples, world, rank, step, say)
    loader = DataLoader(view, batch_size=tc.batch_size, sampler=sampler, collate_fn=collate,
                        drop_last=len(view) // world >= tc.batch_size, num_workers=tc.num_workers)
    model: torch.nn.Module = net
    if world > 1:
        model = torch.nn.parallel.DistributedDataParallel(net, device_ids=[device.index] if device.type == "cuda" else None)
    gen = torch.Generator().manual_seed(tc.seed * 1000 + rank + 31 * step)
    say(f"config={cfg.name} params={n_params(net):,} device={device} world={world} "
        f"samples={len(view)} steps={step}->{tc.steps}")
    t0 = time.time()
    loop = _Loop(cfg, net, model, opt, diffusion, text_enc, gen, device, rank, new_meta, callback)
    history, step = loop.run(loader, sampler, step, progress)
    if rank == 0 and tc.out:
        save_checkpoint(tc.out, net, cfg, step)
        save_checkpoint(resume_path(tc.out), net, cfg, step, opt, extra=new_meta)
    if world > 1:
        dist.barrier()
    return {"history": history, "step": step, "out": tc.out, "net": net, "seconds": time.time() - t0, "rank": rank}


class _Loop:
    """The optimiser steps: LR schedule, losses, clip and step, progress bar, periodic resume checkpoints."""

    def __init__(self, cfg: FlowConfig, net: FlowNet, model: torch.nn.Module, opt: torch.optim.Optimizer,
                 diffusion: Diffusion, text_enc: Any, gen: torch.Generator, device: torch.device, rank: int,
                 new_meta: dict[str, str], callback: Callable[[int, torch.nn.Module], None] | None) -> None:
        self.cfg, self.net, self.model, self.opt, self.diffusion = cfg, net, model, opt, diffusion
        self.text_enc, self.gen, self.device, self.rank = text_enc, gen, device, rank
        self.new_meta, self.callback = new_meta, callback

    def run(self, loader: DataLoader, sampler: Any, step: int, progress: bool) -> tuple[list[dict[str, float]], int]:
        """Epochs over `loader` until cfg.train.steps → (one loss record per step, the last step)."""
        from tqdm import tqdm

        tc = self.cfg.train
        history: list[dict[str, float]] = []
        bar = tqdm(total=tc.steps, initial=step, disable=self.rank != 0 or not progress, dynamic_ncols=True)
        self.model.train()
        epoch, ema = 0, None
        while step < tc.steps:
            if isinstance(sampler, DistributedSampler):
                sampler.set_epoch(epoch)
            for batch in loader:
                if step >= tc.steps:
                    break
                rec = self.step(batch, step)
                step += 1
                rec["it"] = step  # the optimiser step ("step" is L_step)
                history.append(rec)
                ema = rec["loss"] if ema is None else 0.95 * ema + 0.05 * rec["loss"]
                bar.update(1)
                if step % tc.log_every == 0 or step == tc.steps:
                    bar.set_postfix(loss=f"{ema:.4f}", diff=f"{rec['diff']:.3f}", acc=f"{rec['acc']:.3f}")
                if self.rank == 0 and tc.ckpt_every and step % tc.ckpt_every == 0 and step < tc.steps:
                    save_checkpoint(resume_path(tc.out), self.net, self.cfg, step, self.opt, extra=self.new_meta)
                if self.callback is not None and self.rank == 0:
                    self.callback(step, self.net)
            epoch += 1
        bar.close()
        return history, step

    def step(self, batch: dict[str, Any], step: int) -> dict[str, float]:
        """One optimiser step at `step` (0-based) → its losses."""
        batch = {k: v.to(self.device) if torch.is_tensor(v) else v for k, v in batch.items()}
        text = self.text_enc.encode(batch["text"]).to(self.device)
        for g in self.opt.param_groups:
            g["lr"] = lr_at(step, self.cfg) * g.get("lr_mult", 1.0)
        losses = compute_losses(self.model, self.diffusion, self.cfg, batch, text, self.gen)
        optimizer_step(self.opt, losses["loss"], self.net.parameters(), self.cfg.train.grad_clip)
        return {k: float(v.detach()) for k, v in losses.items()}


# ----------------------------------------------------------------------------- multi-process on one host

def _worker(rank: int, world: int, cfg_json: str, port: int, out_dir: str) -> None:
    os.environ.update({"RANK": str(rank), "LOCAL_RANK": str(rank), "WORLD_SIZE": str(world),
                       "MASTER_ADDR": "127.0.0.1", "MASTER_PORT": str(port)})
    torch.set_num_threads(1)
    res = train(FlowConfig.from_json(cfg_json), progress=False)
    torch.save({k: v.cpu() for k, v in res["net"].state_dict().items()}, os.path.join(out_dir, f"rank{rank}.pt"))
    with open(os.path.join(out_dir, f"rank{rank}.json"), "w") as f:
        json.dump([h["loss"] for h in res["history"]], f)
    dist.destroy_process_group()


def spawn_local(cfg: FlowConfig, nprocs: int, out_dir: str, port: int | None = None) -> None:
    """Run `train` in `nprocs` local processes (like torchrun); each rank saves its final
    state to out_dir/rank{r}.pt and its loss history to rank{r}.json."""
    import socket

    import torch.multiprocessing as mp

    if port is None:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
    os.makedirs(out_dir, exist_ok=True)
    mp.spawn(_worker, args=(nprocs, cfg.to_json(), port, out_dir), nprocs=nprocs, join=True)


# ----------------------------------------------------------------------------- CLI

def build_config(name: str, overrides: Sequence[str] = ()) -> FlowConfig:
    """Preset name or JSON path, then `section.field=value` overrides (values JSON when they parse, else text;
    bridgeact/spec/overrides.py)."""
    from bridgeact.spec.overrides import split_override

    if name in PRESETS:
        cfg = preset(name)
    elif os.path.isfile(name):
        with open(name) as f:
            cfg = FlowConfig.from_dict(json.load(f))
    else:
        raise ValueError(f"unknown config `{name}`: not a preset ({', '.join(PRESETS)}) nor a JSON file")
    sections: dict[str, dict[str, Any]] = {}
    for ov in overrides:
        path, value = split_override(ov)
        if len(path) != 2:
            raise ValueError(f"--set {ov}: write SECTION.FIELD=VALUE")
        sections.setdefault(path[0], {})[path[1]] = value
    return cfg.replace(**sections) if sections else cfg


def main(argv: Sequence[str] | None = None) -> int:
    """`python -m bridgeact.flow.train` / torchrun: the same command line as `bridgeact train` (flow/train_args.py)."""
    from bridgeact.flow.train_args import main as train_main

    return train_main(argv)


def run(a: Any) -> int:
    """Train from parsed, checked `bridgeact train` arguments (flow/train_args.py)."""
    over = list(a.set)
    for flag, key in (("data", "train.data"), ("out", "train.out"), ("steps", "train.steps"),
                      ("batch_size", "train.batch_size"), ("lr", "train.lr"), ("seed", "train.seed"),
                      ("device", "train.device")):
        v = getattr(a, flag)
        if v is not None:
            over.append(f"{key}={json.dumps(v)}")
    try:
        cfg = build_config(a.config, over)
    except (ValueError, TypeError, OSError) as e:
        print(f"bridgeact train: {e}", file=sys.stderr)
        return 2
    if not cfg.train.data:
        print("bridgeact train: --data is required: a dataset folder with manifest.json (`bridgeact data build`) "
              "or synthetic:N.", file=sys.stderr)
        return 2
    val = None
    if a.val_every > 0 and int(os.environ.get("RANK", "0")) == 0:
        from bridgeact.flow.model.evaluate import ValCallback

        val = ValCallback(cfg, cfg.train.data, every=a.val_every, n=a.val_n)
    res = train(cfg, resume=a.resume, progress=not a.quiet, callback=val, init=a.init)
    if res["rank"] == 0:
        h = res["history"]
        last = sum(r["loss"] for r in h[-50:]) / max(1, len(h[-50:]))
        rep = {"out": res["out"], "step": res["step"], "loss_last50": last, "seconds": round(res["seconds"], 1)}
        if val is not None:
            rep.update(val.finish(res["net"], res["step"]))
        print(json.dumps(rep))
    if dist.is_initialized():
        dist.destroy_process_group()
    return 0


if __name__ == "__main__":
    sys.exit(main())
