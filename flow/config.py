"""Dataclass configs for the motion-affordance diffusion model (paper §III-C).

`FlowConfig` bundles the model, diffusion, loss and training configs; each
validates itself in `__post_init__`. Presets: `tiny` (tests, a few thousand
parameters), `small` (quick CPU sanity runs), `default` (shipped model size).
`FlowConfig.to_json()` / `FlowConfig.from_json()` round-trip through the
safetensors checkpoint metadata.
"""
from __future__ import annotations

import dataclasses
import json
import re
from dataclasses import asdict, dataclass, field
from typing import Any

from bridgeact.flow.base import HORIZON


def _check(cond: bool, msg: str) -> None:
    if not cond:
        raise ValueError(msg)


def _pos(name: str, v: float) -> None:
    _check(v > 0, f"`{name}` must be > 0, got {v}")


def _nonneg(name: str, v: float) -> None:
    _check(v >= 0, f"`{name}` must be >= 0, got {v}")


@dataclass
class ModelConfig:
    horizon: int = HORIZON  # T frames; m = T - 1 displacement steps
    # PointNeXt encoder-decoder
    width: int = 32  # stem embedding width (level 0)
    stage_widths: tuple[int, ...] = (64, 128, 256)  # one set-abstraction stage each
    stage_strides: tuple[int, ...] = (8, 4, 4)  # scene points kept per stage = N / stride
    stage_blocks: tuple[int, ...] = (1, 1, 0)  # InvResMLP blocks after each SA stage
    k_neighbors: int = 16
    expansion: int = 2  # InvResMLP hidden = expansion * width
    radius: float = 0.05  # relative-position scale of level 1 (m); doubles per stage
    keep_queries: bool = True  # FPS always keeps the query anchors at every level
    global_context: bool = True  # append max-pooled coarsest-level features to H_Q before fusion
    fps_max_iters: int = 64  # 0 = exact FPS; else FPS within kd-cells, <= this many sequential steps
    n_freqs: int = 6  # Fourier bands of gamma(q)
    fourier_base: float = 0.02  # finest wavelength-ish scale (m) of gamma(q)
    # text
    text_encoder: str = "minilm"  # see flow.text.TEXT_ENCODERS
    text_dim: int = 384
    text_path: str = ""  # local weights for "clip"
    fusion: str = "late"  # "late" (paper) | "early" (ablation)
    d_cond: int = 128
    # Each query's offset from the centroid of its own role's queries (q - mean(Q_tool) for tool rows),
    # Fourier-embedded and added to C through a zero-initialised linear layer: the lever arm a rigid
    # turn needs (Δq_i = t + ω × (q_i - c)). On in every shipped checkpoint; zero-init, so --init can warm-start
    # a model without it.
    role_offset: bool = False
    # Each query's view of the other role's queries (`flow.model.network.CrossRole`): relative positions
    # and conditions of the other role, max-pooled, added to C through a zero-initialised layer (a warm
    # start computes the same C). Off in every shipped checkpoint.
    cross_role: bool = False
    cross_dim: int = 64
    # Origin of the network's local frame (`flow.dataset.local_frame`; its axes: `axes` below):
    # "queries" — the centroid of all queries (every shipped checkpoint); "target" — the centroid of
    # the target-role queries, so a tool query's input position is its offset from the target and the
    # approach toward the target is a function of the input (falls back to all queries without a target).
    frame: str = "queries"
    # Axes of that frame (`flow.dataset.local_axes`): "world" (every shipped checkpoint) or
    # "target" — turned about the vertical so x lies along the target queries' principal horizontal axis
    # (a hook's peg), for a specialist whose tool must be turned against the target's direction
    axes: str = "world"
    # transformer denoiser
    d_model: int = 64
    n_heads: int = 2
    n_layers: int = 2
    ff_mult: int = 2
    dropout: float = 0.0

    def __post_init__(self) -> None:
        self.stage_widths = tuple(int(v) for v in self.stage_widths)
        self.stage_strides = tuple(int(v) for v in self.stage_strides)
        self.stage_blocks = tuple(int(v) for v in self.stage_blocks)
        _check(self.horizon >= 2, f"`horizon` must be >= 2, got {self.horizon}")
        n = len(self.stage_widths)
        _check(n >= 1, "`stage_widths` must name at least one stage")
        _check(
            len(self.stage_strides) == n and len(self.stage_blocks) == n,
            f"`stage_widths`, `stage_strides` and `stage_blocks` must have the same length, "
            f"got {n}, {len(self.stage_strides)} and {len(self.stage_blocks)}",
        )
        for s in self.stage_strides:
            _check(s >= 1, f"`stage_strides` must be >= 1, got {self.stage_strides}")
        for name in ("width", "k_neighbors", "expansion", "n_freqs", "text_dim", "d_cond",
                     "d_model", "n_heads", "n_layers", "ff_mult", "cross_dim"):
            _pos(name, getattr(self, name))
        _pos("radius", self.radius)
        _check(self.fps_max_iters >= 0, f"`fps_max_iters` must be >= 0, got {self.fps_max_iters}")
        _pos("fourier_base", self.fourier_base)
        _check(0.0 <= self.dropout < 1.0, f"`dropout` must be in [0, 1), got {self.dropout}")
        _check(
            self.d_model % self.n_heads == 0,
            f"`d_model` must be divisible by `n_heads`, got {self.d_model} and {self.n_heads}",
        )
        _check(self.fusion in ("late", "early"), f"`fusion` must be 'late' or 'early', got {self.fusion!r}")
        _check(self.frame in ("queries", "target"), f"`frame` must be 'queries' or 'target', got {self.frame!r}")
        _check(self.axes in ("world", "target"), f"`axes` must be 'world' or 'target', got {self.axes!r}")

    @property
    def m(self) -> int:
        return self.horizon - 1

    @property
    def late_text(self) -> bool:
        return self.fusion == "late"


def split_ops(text: str) -> tuple[str, ...]:
    """"cut+hang_on" / "cut,hang_on" → ("cut", "hang_on"); "" → ()."""
    return tuple(o for o in re.split(r"[,+\s]+", text) if o)


@dataclass
class DiffusionConfig:
    n_steps: int = 100  # K training diffusion steps
    schedule: str = "cosine"  # "cosine" | "linear"
    beta_start: float = 1e-4  # linear schedule only
    beta_end: float = 2e-2
    disp_scale: float = 0.05  # x_0 = (q^t - q^{t-1}) / disp_scale  (m)
    sample_steps: int = 3  # DDIM steps at inference (leading spacing: k = 66, 33, 0)
    n_samples: int = 4  # M samples per query set (evaluation passes M = 10)
    eta: float = 0.0  # DDIM eta (0 = deterministic given x_K)
    spacing: str = "leading"  # DDIM timesteps: "leading" (i·K/S) | "linspace" (K-1 → 0)
    clip_x0: float = 4.0  # clamp of x̂_0 during sampling, normalised units (0.2 m per step; 0 = off)
    aggregate: str = "mean"  # "mean" | "medoid" over the M samples
    # target guidance at sampling (classifier-free style): the tool rows' ε = ε_u + w (ε_c − ε_u), ε_u the
    # prediction without the target (`flow.augment.without_target`); 1 = the plain conditional model.
    # Needs a model trained with `train.drop_target_p` > 0.
    guidance: float = 1.0
    guidance_ops: str = ""  # the ops it applies to ("cut" or "cut+hang_on"; "," also separates); "" = all

    def guided_ops(self) -> tuple[str, ...]:
        return split_ops(self.guidance_ops)

    def __post_init__(self) -> None:
        _check(self.n_steps >= 2, f"`n_steps` must be >= 2, got {self.n_steps}")
        _check(self.schedule in ("cosine", "linear"), f"`schedule` must be 'cosine' or 'linear', got {self.schedule!r}")
        _check(
            0 < self.beta_start < self.beta_end < 1,
            f"`beta_start` < `beta_end` must lie in (0, 1), got {self.beta_start} and {self.beta_end}",
        )
        _pos("disp_scale", self.disp_scale)
        _check(
            1 <= self.sample_steps <= self.n_steps,
            f"`sample_steps` must be in [1, n_steps={self.n_steps}], got {self.sample_steps}",
        )
        _check(self.n_samples >= 1, f"`n_samples` must be >= 1, got {self.n_samples}")
        _nonneg("eta", self.eta)
        _nonneg("clip_x0", self.clip_x0)
        _check(self.spacing in ("leading", "linspace"), f"`spacing` must be 'leading' or 'linspace', got {self.spacing!r}")
        _check(self.aggregate in ("mean", "medoid"), f"`aggregate` must be 'mean' or 'medoid', got {self.aggregate!r}")
        _nonneg("guidance", self.guidance)


@dataclass
class LossConfig:
    lambda_diff: float = 1.0
    lambda_step: float = 0.5
    lambda_acc: float = 0.5
    acc_mix: float = 0.5  # λ in L_acc: (1-λ) mean_i r_i + λ Σ w_i r_i / Σ w_i
    min_snr_gamma: float = 5.0  # α(k) = min(SNR(k), γ) / SNR(k); 0 disables (α = 1)
    motion_weighting: bool = True  # w_i = g(mean_t |Δq_i^t|); False → w_i = 1 (ablation)
    motion_beta: float = 4.0  # g(x) = 1 + motion_beta * x / motion_scale
    motion_scale: float = 0.05  # m per step
    robust: str = "huber"  # ρ: "huber" | "charbonnier" | "l2"
    robust_delta: float = 1.0  # Huber δ / Charbonnier ε, normalised units
    aux_snr_cap: float = 1.0  # L_step / L_acc of a sample weighted by min(SNR(k), cap)/cap; 0 = unweighted
    lambda_rigid: float = 0.0  # L_rig: the tool rows' motion about their centroid (their turn); 0 = off

    def __post_init__(self) -> None:
        for name in ("lambda_diff", "lambda_step", "lambda_acc", "min_snr_gamma", "motion_beta", "aux_snr_cap", "lambda_rigid"):
            _nonneg(name, getattr(self, name))
        _check(0.0 <= self.acc_mix <= 1.0, f"`acc_mix` must be in [0, 1], got {self.acc_mix}")
        _pos("motion_scale", self.motion_scale)
        _pos("robust_delta", self.robust_delta)
        _check(self.robust in ("huber", "charbonnier", "l2"), f"`robust` must be 'huber', 'charbonnier' or 'l2', got {self.robust!r}")
        _check(self.lambda_diff + self.lambda_step + self.lambda_acc > 0, "at least one of the loss weights must be > 0")


@dataclass
class TrainConfig:
    data: str = ""  # dataset root (manifest.json); "synthetic:N" builds make_synthetic(N)
    out: str = "runs/flow.safetensors"
    steps: int = 2000
    batch_size: int = 8  # per process
    lr: float = 1e-3
    weight_decay: float = 1e-4
    warmup: int = 100
    grad_clip: float = 1.0
    seed: int = 0
    n_scene: int = 2048  # scene points per training sample (random subset); also the predictor's cap
    n_query: int = 64  # queries per training sample (random subset, roles kept)
    ckpt_every: int = 500  # steps between resume checkpoints (0 = only at the end)
    log_every: int = 50
    device: str = "auto"  # "auto" | "cpu" | "cuda"
    num_workers: int = 0
    op_balance: float = 0.0  # sampling weight ∝ (clips of the op)^-op_balance: 0 uniform over clips, 1 over ops
    # sampling weight × (1 + turn_balance · min(turn, 60°) / 30°), turn = the tool queries' rigid rotation
    # over the clip (Kabsch, first → last frame): clips that tilt / turn the tool drawn more often
    turn_balance: float = 0.0
    # clips left out of training: a regular expression matched (re.search) against "<op>:<episode>",
    # e.g. "^press:.*_ego" drops the head-camera press clips (their hand proxy sits on the back of the
    # hand, ≈ 5 cm above the button, benchmarks/data/proxy_contact.py). "" keeps every clip.
    drop_clips: str = ""
    # ops whose clips of the way back after the act are left out (flow/data/phases.py: a pour turning
    # the cup back upright — the runtime's retreat does that): "pour"; "" keeps them
    drop_return_ops: str = ""
    # clips drawn `boost`× as often (on top of op_balance / turn_balance): a regular expression matched
    # (re.search) against "<op>:<episode>", e.g. the perturbed demonstrations of `data record --perturb`
    # ("^cut:cut_5000_"), whose corrections are a few clips per episode. "" boosts none.
    boost_clips: str = ""
    boost: float = 1.0
    # learning-rate multiplier for the modules a warm start (--init) adds (e.g. `cross_role`): a new,
    # zero-initialised layer learns at lr × new_lr_mult while the warm-started weights keep lr
    new_lr_mult: float = 1.0
    # target-shift augmentation (`flow.augment.shift_target`): clips of these ops ("cut,hang_on") whose
    # tool ends within shift_near m of the target have, with probability shift_p, the target moved by up
    # to shift_m horizontally and the tool's motion bent to follow it. "" = off
    shift_ops: str = ""
    shift_m: float = 0.03
    shift_p: float = 0.5
    shift_near: float = 0.08
    # condition dropout for target guidance (`diffusion.guidance`): with probability drop_target_p a
    # clip that has both roles is shown without its target (tool queries only, the scene points by the
    # target removed: `flow.augment.without_target`), so the model also learns the target-free motion
    drop_target_p: float = 0.0
    drop_target_ops: str = ""  # the ops whose clips it applies to ("cut,hang_on"); "" = every op
    # tool-turn augmentation (`flow.augment.turn_tool`): clips of these ops ("hang_on") have, with
    # probability turn_p, the held tool (its rows and the scene points on it) turned about the vertical
    # by up to ±turn_deg at the first frame, and its motion turning back to the demonstration by the
    # last: the turn an off-turned tool needs can only be read from how it sits against the target
    turn_ops: str = ""
    turn_deg: float = 30.0
    turn_p: float = 0.5
    turn_near: float = 0.0  # only clips whose tool ends within this many m (horizontally) of the target; 0 = all

    def __post_init__(self) -> None:
        for name in ("steps", "batch_size", "n_scene", "n_query", "log_every"):
            _check(getattr(self, name) >= 1, f"`{name}` must be >= 1, got {getattr(self, name)}")
        _pos("lr", self.lr)
        for name in ("weight_decay", "warmup", "grad_clip", "ckpt_every", "num_workers"):
            _nonneg(name, getattr(self, name))
        _check(self.device in ("auto", "cpu", "cuda"), f"`device` must be 'auto', 'cpu' or 'cuda', got {self.device!r}")
        _check(0.0 <= self.op_balance <= 1.0, f"`op_balance` must be in [0, 1], got {self.op_balance}")
        _nonneg("turn_balance", self.turn_balance)
        if self.drop_return_ops:
            from bridgeact.flow.data.phases import RETURN_OPS

            bad = [o for o in self.drop_return_ops.split(",") if o and o not in RETURN_OPS]
            _check(not bad, f"`drop_return_ops` must be a comma list of {', '.join(RETURN_OPS)}, got "
                            f"{self.drop_return_ops!r}")
        _pos("boost", self.boost)
        _pos("new_lr_mult", self.new_lr_mult)
        _pos("shift_m", self.shift_m)
        _pos("shift_near", self.shift_near)
        _check(0.0 <= self.shift_p <= 1.0, f"`shift_p` must be in [0, 1], got {self.shift_p}")
        _check(0.0 < self.turn_deg <= 90.0, f"`turn_deg` must be in (0, 90], got {self.turn_deg}")
        _check(0.0 <= self.turn_p <= 1.0, f"`turn_p` must be in [0, 1], got {self.turn_p}")
        _nonneg("turn_near", self.turn_near)
        _check(0.0 <= self.drop_target_p < 1.0, f"`drop_target_p` must be in [0, 1), got {self.drop_target_p}")
        for name in ("drop_clips", "boost_clips"):
            try:
                re.compile(getattr(self, name))
            except re.error as e:
                raise ValueError(f"`{name}` must be a regular expression, got {getattr(self, name)!r} ({e})") from None


@dataclass
class FlowConfig:
    model: ModelConfig = field(default_factory=ModelConfig)
    diffusion: DiffusionConfig = field(default_factory=DiffusionConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    name: str = "custom"

    def __post_init__(self) -> None:
        for key, cls in (("model", ModelConfig), ("diffusion", DiffusionConfig), ("loss", LossConfig), ("train", TrainConfig)):
            v = getattr(self, key)
            if isinstance(v, dict):
                setattr(self, key, _from_dict(cls, v, key))
            elif not isinstance(v, cls):
                raise ValueError(f"`{key}` must be a {cls.__name__} or dict, got {type(v).__name__}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "FlowConfig":
        return _from_dict(cls, d, "config")

    @classmethod
    def from_json(cls, s: str) -> "FlowConfig":
        return cls.from_dict(json.loads(s))

    def replace(self, **sections: dict[str, Any]) -> "FlowConfig":
        """Copy with per-section overrides: cfg.replace(train={"steps": 10})."""
        d = self.to_dict()
        for sec, over in sections.items():
            if sec == "name":
                d["name"] = over
                continue
            if sec not in d:
                raise ValueError(f"unknown config section `{sec}`")
            for k in over:
                if k not in d[sec]:
                    raise ValueError(f"unknown field `{sec}.{k}`")
            d[sec].update(over)
        return FlowConfig.from_dict(d)


def _from_dict(cls: type, d: dict[str, Any], where: str) -> Any:
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(d) - names)
    if unknown:
        raise ValueError(f"unknown field(s) in `{where}`: {', '.join(unknown)}")
    return cls(**d)


def preset(name: str) -> FlowConfig:
    """`tiny` (tests), `small` (CPU sanity runs), `default` (shipped size)."""
    if name == "tiny":
        return FlowConfig(
            name="tiny",
            model=ModelConfig(width=8, stage_widths=(16, 16), stage_strides=(4, 4), stage_blocks=(1, 0),
                              k_neighbors=8, n_freqs=2, text_encoder="hash", text_dim=16, d_cond=16,
                              d_model=16, n_heads=2, n_layers=1, ff_mult=2),
            diffusion=DiffusionConfig(n_steps=50, sample_steps=5, n_samples=4),
            train=TrainConfig(steps=200, batch_size=4, lr=3e-3, warmup=10, n_scene=128, n_query=16,
                              ckpt_every=0, log_every=50, data="synthetic:64"),
        )
    if name == "small":
        return FlowConfig(
            name="small",
            model=ModelConfig(width=16, stage_widths=(32, 64), stage_strides=(4, 4), stage_blocks=(1, 1),
                              k_neighbors=12, n_freqs=4, text_encoder="minilm", text_dim=384, d_cond=64,
                              d_model=48, n_heads=2, n_layers=2),
            diffusion=DiffusionConfig(n_steps=100, sample_steps=5, n_samples=8),
            train=TrainConfig(steps=1500, batch_size=8, lr=2e-3, warmup=50, n_scene=512, n_query=48,
                              data="synthetic:512"),
        )
    if name == "default":
        return FlowConfig(name="default")
    raise KeyError(f"unknown preset `{name}`; known: tiny, small, default")


PRESETS = ("tiny", "small", "default")
