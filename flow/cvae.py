"""`cvae`: a General-Flow-style conditional VAE baseline on the flow model's own point encoder.

The condition C_i of query i is computed exactly as in the diffusion model (`FlowNet.condition`:
PointNeXt-style encoder with the queries as anchors, H_Q sliced at the queries, late fusion with
the frozen text embedding and the global scene feature). Per query:

  posterior   q(z_i | x_i, C_i) = N(mu, diag sigma^2),  [mu; log sigma^2] = MLP([C_i; x_i])
  prior       p(z_i) = N(0, I)
  decoder     x̂_i = MLP([C_i; z_i])                      (m × 3 displacement steps)

with x_i = Δq_i^{1:m} / disp_scale as in the diffusion model. Loss (per query, averaged):

  L = ||x̂_i − x_i||² + ||cumsum(x̂_i) − cumsum(x_i)||² + β · KL(q(z_i | x_i, C_i) || N(0, I))

(reconstruction of the steps and of the accumulated displacement, β = `beta`). Sampling draws
z ~ N(0, I) per query, M times; the encoder runs once. Trained by `train_cvae` with the same
`TrainView` batches (random scene / query subsets in the local frame) as the diffusion model.
"""
from __future__ import annotations

import json
import logging
import math
import os
import time
from typing import Any, Sequence

import numpy as np
import torch
from safetensors import safe_open
from safetensors.torch import save_file
from torch import Tensor, nn

from bridgeact.flow.base import FlowPredictor, FlowQuery
from bridgeact.flow.config import FlowConfig
from bridgeact.flow.model.network import FlowNet, add_condition_modules
from bridgeact.flow.model.predictor import DiffusionFlow

log = logging.getLogger(__name__)

FORMAT = "bridgeact-cvae/1"


def _mlp(d_in: int, hidden: int, d_out: int, layers: int = 2) -> nn.Sequential:
    mods: list[nn.Module] = []
    d = d_in
    for _ in range(layers):
        mods += [nn.Linear(d, hidden), nn.GELU()]
        d = hidden
    mods.append(nn.Linear(d, d_out))
    return nn.Sequential(*mods)


class CVAENet(nn.Module):
    """Same encoder + fusion as `FlowNet`; per-query posterior and decoder MLPs."""

    condition = FlowNet.condition  # identical conditioning code path: (B, Ns, 6), (B, Nq, 3), roles, text → C

    def __init__(self, cfg: FlowConfig, z_dim: int = 8, hidden: int = 128) -> None:
        super().__init__()
        mc = cfg.model
        self.cfg = mc  # FlowNet.condition reads self.cfg (a ModelConfig)
        self.z_dim, self.hidden, self.m = z_dim, hidden, mc.m
        add_condition_modules(self, mc)
        self.posterior = _mlp(mc.d_cond + 3 * mc.m, hidden, 2 * z_dim)
        self.decoder = _mlp(mc.d_cond + z_dim, hidden, 3 * mc.m, layers=3)

    def encode(self, cond: Tensor, x0: Tensor) -> tuple[Tensor, Tensor]:
        """cond (B, Nq, d_cond), x0 (B, Nq, m, 3) → mu, logvar (B, Nq, z)."""
        h = self.posterior(torch.cat([cond, x0.flatten(-2)], dim=-1))
        mu, logvar = h.chunk(2, dim=-1)
        return mu, logvar.clamp(-10.0, 6.0)

    def decode(self, cond: Tensor, z: Tensor) -> Tensor:
        """cond (B, Nq, d_cond), z (B, Nq, z) → x̂ (B, Nq, m, 3)."""
        out = self.decoder(torch.cat([cond, z], dim=-1))
        return out.view(*out.shape[:-1], self.m, 3)

    def forward(self, scene: Tensor, queries: Tensor, roles: Tensor, text: Tensor, x0: Tensor,
                gen: torch.Generator | None = None) -> dict[str, Tensor]:
        cond = self.condition(scene, queries, roles, text)
        mu, logvar = self.encode(cond, x0)
        eps = torch.randn(mu.shape, generator=gen).to(mu.device)
        z = mu + (0.5 * logvar).exp() * eps
        return {"x_hat": self.decode(cond, z), "mu": mu, "logvar": logvar}


def cvae_loss(x_hat: Tensor, x0: Tensor, mu: Tensor, logvar: Tensor, beta: float) -> dict[str, Tensor]:
    """Per-query terms averaged over batch and queries (normalised units)."""
    rec = (x_hat - x0).pow(2).sum((-1, -2)).mean()
    acc = (x_hat.cumsum(-2) - x0.cumsum(-2)).pow(2).sum((-1, -2)).mean()
    kl = (0.5 * (mu.pow(2) + logvar.exp() - 1.0 - logvar)).sum(-1).mean()
    return {"loss": rec + acc + beta * kl, "rec": rec, "acc": acc, "kl": kl}


# ----------------------------------------------------------------------------- checkpoint

def save_cvae(path: str, net: CVAENet, cfg: FlowConfig, info: dict[str, Any]) -> str:
    meta = {"format": FORMAT, "config": cfg.to_json(),
            "cvae": json.dumps({"z_dim": net.z_dim, "hidden": net.hidden, **info})}
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    save_file({k: v.detach().cpu().contiguous() for k, v in net.state_dict().items()}, path + ".tmp", metadata=meta)
    os.replace(path + ".tmp", path)
    return path


def load_cvae(path: str) -> tuple[CVAENet, FlowConfig, dict[str, Any]]:
    with safe_open(path, framework="pt", device="cpu") as f:
        meta = f.metadata() or {}
        tensors = {k: f.get_tensor(k) for k in f.keys()}
    if meta.get("format") != FORMAT:
        raise ValueError(f"{path}: not a CVAE checkpoint (format={meta.get('format')!r})")
    cfg = FlowConfig.from_json(meta["config"])
    info = json.loads(meta["cvae"])
    net = CVAENet(cfg, z_dim=int(info["z_dim"]), hidden=int(info["hidden"]))
    net.load_state_dict(tensors)
    return net.eval(), cfg, info


# ----------------------------------------------------------------------------- training

def train_cvae(cfg: FlowConfig, samples: Sequence[dict[str, Any]] | Any, steps: int, *, beta: float = 0.1,
               z_dim: int = 8, hidden: int = 128, max_seconds: float = 0.0, seed: int = 0,
               progress: bool = True) -> tuple[CVAENet, dict[str, Any]]:
    """AdamW with the diffusion model's warm-up + cosine schedule, batches from `TrainView`.

    Stops after `steps` or `max_seconds` (0 = no time cap), whichever first.
    """
    from torch.utils.data import DataLoader, RandomSampler

    from bridgeact.flow.dataset import TrainView, collate
    from bridgeact.flow.text import make_text_encoder
    from bridgeact.flow.train import lr_at, optimizer_step

    cfg = cfg.replace(train={"steps": max(1, steps), "seed": seed})
    tc = cfg.train
    torch.manual_seed(seed)
    net = CVAENet(cfg, z_dim=z_dim, hidden=hidden)
    opt = torch.optim.AdamW(net.parameters(), lr=tc.lr, weight_decay=tc.weight_decay)
    text_enc = make_text_encoder(cfg.model.text_encoder, cfg.model.text_dim, cfg.model.text_path)
    view = TrainView(samples, tc.n_scene, tc.n_query, cfg.diffusion.disp_scale, seed=seed + 17,
                     frame=cfg.model.frame, axes=cfg.model.axes)
    loader = DataLoader(view, batch_size=tc.batch_size, sampler=RandomSampler(view, generator=torch.Generator().manual_seed(seed)),
                        collate_fn=collate, drop_last=len(view) >= tc.batch_size)
    gen = torch.Generator().manual_seed(seed + 1)
    net.train()
    step, t0, hist = 0, time.time(), []
    while step < steps:
        for batch in loader:
            if step >= steps or (max_seconds and time.time() - t0 > max_seconds):
                break
            text = text_enc.encode(batch["text"])
            for g in opt.param_groups:
                g["lr"] = lr_at(step, cfg)
            out = net(batch["scene"], batch["queries"], batch["roles"], text, batch["x0"], gen)
            losses = cvae_loss(out["x_hat"], batch["x0"], out["mu"], out["logvar"], beta)
            optimizer_step(opt, losses["loss"], net.parameters(), tc.grad_clip)
            step += 1
            hist.append({k: float(v.detach()) for k, v in losses.items()})
            if progress and (step % 100 == 0 or step == steps):
                last = hist[-100:]
                log.info("cvae step %d/%d loss %.4f rec %.4f kl %.3f [%.0f s]", step, steps,
                         np.mean([h["loss"] for h in last]), np.mean([h["rec"] for h in last]),
                         np.mean([h["kl"] for h in last]), time.time() - t0)
        else:
            continue
        break
    net.eval()
    info = {"steps": step, "seconds": round(time.time() - t0, 1), "beta": beta, "batch_size": tc.batch_size,
            "loss_first20": float(np.mean([h["loss"] for h in hist[:20]])) if hist else math.nan,
            "loss_last20": float(np.mean([h["loss"] for h in hist[-20:]])) if hist else math.nan,
            "loss_last100": float(np.mean([h["loss"] for h in hist[-100:]])) if hist else math.nan}
    return net, info


# ----------------------------------------------------------------------------- predictor

class CVAEFlow(FlowPredictor):
    """FlowPredictor over a trained `CVAENet`: M samples by sampling z ~ N(0, I) per query."""

    name = "cvae"

    def __init__(self, net: CVAENet | None = None, cfg: FlowConfig | None = None, checkpoint: str | None = None,
                 n_samples: int = 10, text_encoder: Any = None) -> None:
        from bridgeact.flow.text import make_text_encoder

        if checkpoint is not None:
            net, cfg, _ = load_cvae(checkpoint)
        if net is None or cfg is None:
            raise ValueError("CVAEFlow needs `checkpoint=` or both `net=` and `cfg=`")
        self.net, self.cfg = net.eval(), cfg
        self.n_samples = n_samples
        self.max_scene = cfg.train.n_scene
        m = cfg.model
        self.text = text_encoder or make_text_encoder(m.text_encoder, m.text_dim, m.text_path)
        self.horizon = m.horizon
        self.device = torch.device("cpu")

    _inputs = DiffusionFlow._inputs  # same local frame, scene cap and text embedding as the diffusion model
    _axes = DiffusionFlow._axes

    @torch.inference_mode()
    def sample(self, query: FlowQuery, seed: int = 0, n_samples: int | None = None) -> np.ndarray:
        """(M, Nq, T, 3) absolute positions."""
        m_samples = n_samples or self.n_samples
        scene, q, roles, text = self._inputs(query, seed)
        cond = self.net.condition(scene, q, roles, text).expand(m_samples, -1, -1)  # (M, Nq, d)
        gen = torch.Generator().manual_seed(int(seed))
        z = torch.randn((m_samples, cond.shape[1], self.net.z_dim), generator=gen)
        R = torch.from_numpy(self._axes(query))  # local → world axes, as DiffusionFlow
        disp = self.net.decode(cond, z) * self.cfg.diffusion.disp_scale @ R  # (M, Nq, m, 3)
        q0 = torch.from_numpy(query.queries.astype(np.float32))
        flow = torch.cat([q0.expand(m_samples, -1, 3).unsqueeze(2), q0[None, :, None] + disp.cumsum(2)], dim=2)
        return flow.numpy()

    def predict(self, query: FlowQuery, seed: int = 0) -> np.ndarray:
        return self.sample(query, seed).mean(0).astype(np.float32)
