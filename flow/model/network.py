"""FlowNet: PointNeXt query features + text fusion + prefix-token transformer denoiser.

  H_Q = PointNeXt(P, Q_tool, Q_target)|_Q              (B, Nq, C)
  C   = Fuse(H_Q, z_l) = MLP([H_Q; z_l; g])              (B, Nq, d_cond)   late fusion
        (+ W_o [o; γ(o)], o = q - mean of q's role's queries, with `role_offset`)
        (g: max-pooled coarsest-level feature, scene-wide context; `global_context`)
        (+ W_r max_{j ∈ other role} MLP(W_d [d_ij; γ(d_ij)] + W_n C_j), d_ij = q_j - q_i, with `cross_role`:
         each query's view of the other role's queries, so a tool query can see where the target is)
        (early fusion: z_l is added to every point embedding and C = MLP(H_Q))
  per query: tokens [c_cond; x_k^1 .. x_k^m]             (B*Nq, m+1, d_model)
        c_cond = W_c C + MLP(sinusoid(k)),  x_k^t token = W_x x_k^t + p_t
  ε̂ = W_out(TransformerEncoder(tokens))[:, 1:]           (B*Nq, m, 3)
"""
from __future__ import annotations

import math

import torch
from torch import Tensor, nn

from bridgeact.flow.config import ModelConfig
from bridgeact.flow.model.pointnext import PointNeXtQuery, fourier


def sinusoid(k: Tensor, dim: int) -> Tensor:
    """k (B,) → (B, dim) transformer-style timestep embedding."""
    half = dim // 2
    freqs = torch.exp(-math.log(10000.0) * torch.arange(half, device=k.device, dtype=torch.float32) / half)
    ang = k.float().unsqueeze(-1) * freqs
    emb = torch.cat([ang.sin(), ang.cos()], dim=-1)
    return nn.functional.pad(emb, (0, dim - 2 * half))


class Block(nn.Module):
    """Pre-norm transformer encoder layer (SDPA attention: fast for the short m+1 sequences)."""

    def __init__(self, d: int, n_heads: int, d_ff: int, dropout: float) -> None:
        super().__init__()
        self.n1, self.n2 = nn.LayerNorm(d), nn.LayerNorm(d)
        self.qkv = nn.Linear(d, 3 * d)
        self.proj = nn.Linear(d, d)
        self.ff = nn.Sequential(nn.Linear(d, d_ff), nn.GELU(), nn.Dropout(dropout), nn.Linear(d_ff, d))
        self.drop = nn.Dropout(dropout)
        self.h, self.p = n_heads, dropout

    def forward(self, x: Tensor) -> Tensor:
        s, l, d = x.shape  # (S, L, d)
        q, k, v = self.qkv(self.n1(x)).view(s, l, 3, self.h, d // self.h).permute(2, 0, 3, 1, 4)  # (S, H, L, dh)
        a = nn.functional.scaled_dot_product_attention(q, k, v, dropout_p=self.p if self.training else 0.0)
        x = x + self.drop(self.proj(a.transpose(1, 2).reshape(s, l, d)))
        return x + self.drop(self.ff(self.n2(x)))


class Denoiser(nn.Module):
    """Transformer encoder over [c_cond; x_k^{1:m}], one sequence per query."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        d = cfg.d_model
        self.cond_proj = nn.Linear(cfg.d_cond, d)
        self.k_embed = nn.Sequential(nn.Linear(d, d), nn.GELU(), nn.Linear(d, d))
        self.x_proj = nn.Linear(3, d)
        self.pos = nn.Parameter(torch.randn(cfg.m, d) * 0.02)  # learned step position embedding
        self.blocks = nn.ModuleList(Block(d, cfg.n_heads, cfg.ff_mult * d, cfg.dropout) for _ in range(cfg.n_layers))
        self.norm = nn.LayerNorm(d)
        self.out = nn.Linear(d, 3)
        self.d = d

    def forward(self, xk: Tensor, k: Tensor, cond: Tensor) -> Tensor:
        """xk (S, m, 3), k (S,), cond (S, d_cond) → ε̂ (S, m, 3)."""
        c = self.cond_proj(cond) + self.k_embed(sinusoid(k, self.d))  # (S, d)
        x = self.x_proj(xk) + self.pos  # (S, m, d)
        h = torch.cat([c.unsqueeze(1), x], dim=1)  # (S, m+1, d): prefix condition token + step tokens
        for blk in self.blocks:
            h = blk(h)
        return self.out(self.norm(h[:, 1:]))


def add_condition_modules(net: nn.Module, cfg: ModelConfig) -> None:
    """The conditioning that `FlowNet.condition` runs, on `net`: `encoder` (PointNeXtQuery), `fuse` (its
    features, late text and global context → d_cond), `offset_embed`, `cross` (CrossRole or None). FlowNet and
    the CVAE baseline both have it; the attribute names are their checkpoints' keys."""
    net.encoder = PointNeXtQuery(cfg)
    c_in = net.encoder.out_dim + (cfg.text_dim if cfg.late_text else 0)
    c_in += net.encoder.global_dim if cfg.global_context else 0
    net.fuse = nn.Sequential(nn.Linear(c_in, cfg.d_cond), nn.GELU(), nn.Linear(cfg.d_cond, cfg.d_cond))
    net.offset_embed = make_offset_embed(cfg)
    net.cross = CrossRole(cfg) if cfg.cross_role else None


class FlowNet(nn.Module):
    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.cfg = cfg
        add_condition_modules(self, cfg)
        self.denoiser = Denoiser(cfg)

    def condition(self, scene: Tensor, queries: Tensor, roles: Tensor, text: Tensor) -> Tensor:
        """scene (B, Ns, 6), queries (B, Nq, 3), roles (B, Nq), text (B, D) → C (B, Nq, d_cond)."""
        if text.shape[-1] != self.cfg.text_dim:
            raise ValueError(f"text embedding has dim {text.shape[-1]}, the model expects `text_dim`={self.cfg.text_dim}")
        hq, glob = self.encoder.query_features(scene, queries, roles, text if self.cfg.fusion == "early" else None,
                                               with_global=True)
        parts = [hq]  # (B, Nq, C)
        if self.cfg.late_text:
            parts.append(text.unsqueeze(1).expand(-1, hq.shape[1], -1))  # z_l per query (late fusion)
        if self.cfg.global_context:
            parts.append(glob.unsqueeze(1).expand(-1, hq.shape[1], -1))
        c = self.fuse(torch.cat(parts, dim=-1))
        if self.offset_embed is not None:
            off = role_offsets(queries, roles)  # (B, Nq, 3)
            c = c + self.offset_embed(torch.cat([off, fourier(off, self.cfg.n_freqs, self.cfg.fourier_base)], -1))
        if self.cross is not None:
            c = self.cross(c, queries, roles)
        return c

    def eps(self, xk: Tensor, k: Tensor, cond: Tensor) -> Tensor:
        """xk (B, Nq, m, 3), k (B,), cond (B, Nq, d_cond) → ε̂ (B, Nq, m, 3)."""
        b, nq, m, _ = xk.shape
        kk = k.view(b, 1).expand(b, nq).reshape(-1)
        out = self.denoiser(xk.reshape(b * nq, m, 3), kk, cond.reshape(b * nq, -1))
        return out.view(b, nq, m, 3)

    def forward(self, scene: Tensor, queries: Tensor, roles: Tensor, text: Tensor, xk: Tensor, k: Tensor) -> Tensor:
        return self.eps(xk, k, self.condition(scene, queries, roles, text))


class CrossRole(nn.Module):
    """Each query's view of the other role's queries, EdgeConv-style and translation-invariant:

      r_i = max_{j: role_j ≠ role_i} MLP(W_d [d_ij; γ(d_ij)] + W_n C_j),   d_ij = q_j - q_i   (B, Nq, d)
      C_i ← C_i + W_r r_i      (W_r zero-initialised: a warm start computes the same C)

    The per-query denoiser otherwise sees the other role only through the query's PointNeXt
    neighbourhood and the max-pooled scene feature; a tool query's motion toward the target (a blade
    over the fruit, a handle ring over the peg) needs where the target is, relative to it.
    """

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        d = cfg.cross_dim
        self.n_freqs, self.base = cfg.n_freqs, cfg.fourier_base
        self.rel = nn.Linear(3 + 6 * cfg.n_freqs, d)
        self.nbr = nn.Linear(cfg.d_cond, d)
        self.mlp = nn.Sequential(nn.GELU(), nn.Linear(d, d), nn.GELU(), nn.Linear(d, d))
        self.out = nn.Linear(d, cfg.d_cond)
        nn.init.zeros_(self.out.weight)
        nn.init.zeros_(self.out.bias)

    def forward(self, c: Tensor, queries: Tensor, roles: Tensor) -> Tensor:
        """c (B, Nq, d_cond), queries (B, Nq, 3), roles (B, Nq) → c (B, Nq, d_cond)."""
        d = queries.unsqueeze(1) - queries.unsqueeze(2)  # (B, Nq_i, Nq_j, 3): q_j - q_i
        h = self.rel(torch.cat([d, fourier(d, self.n_freqs, self.base)], -1)) + self.nbr(c).unsqueeze(1)
        h = self.mlp(h)  # (B, Nq, Nq, d)
        other = roles.unsqueeze(2) != roles.unsqueeze(1)  # (B, Nq_i, Nq_j)
        h = h.masked_fill(~other.unsqueeze(-1), float("-inf")).amax(2)  # (B, Nq, d)
        h = torch.where(other.any(2, keepdim=True), h, torch.zeros_like(h))  # a role alone: nothing to see
        return c + self.out(h)


def make_offset_embed(cfg: ModelConfig) -> nn.Linear | None:
    """The `role_offset` layer [o; γ(o)] → d_cond, zero-initialised (a warm start from a checkpoint
    without it computes the same C), or None."""
    if not cfg.role_offset:
        return None
    lin = nn.Linear(3 + 6 * cfg.n_freqs, cfg.d_cond)
    nn.init.zeros_(lin.weight)
    nn.init.zeros_(lin.bias)
    return lin


def role_offsets(queries: Tensor, roles: Tensor) -> Tensor:
    """queries (B, Nq, 3), roles (B, Nq) ∈ {0 tool, 1 target} → q_i - mean of the queries with q_i's role."""
    out = torch.zeros_like(queries)
    for r in (0, 1):
        w = (roles == r).unsqueeze(-1).to(queries.dtype)  # (B, Nq, 1)
        c = (queries * w).sum(1, keepdim=True) / w.sum(1, keepdim=True).clamp(min=1)  # (B, 1, 3)
        out = out + w * (queries - c)
    return out


def n_params(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())
