"""Hand-written LoRA adapters for the embedded LM (no peft dependency).

`apply_lora(model, path)` wraps the named linear layers of a transformers causal LM
with `y = W x + (alpha / r) · B A x`, loading A and B from a safetensors file
(agent/weights/smollm2_lora.safetensors, trained by
benchmarks/planner/train_lora.py). Only the deltas are shipped; the base weights
stay those of the GGUF file.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Iterable

WEIGHTS = Path(__file__).resolve().parents[1] / "weights" / "smollm2_lora.safetensors"


def _module(model: Any, name: str) -> tuple[Any, str]:
    parent, _, leaf = name.rpartition(".")
    return (model.get_submodule(parent) if parent else model), leaf


def lora_class():
    import torch

    class LoRALinear(torch.nn.Module):
        def __init__(self, base: torch.nn.Linear, r: int, alpha: float) -> None:
            super().__init__()
            self.base, self.r, self.scale = base, r, alpha / r
            self.A = torch.nn.Parameter(torch.randn(r, base.in_features) / base.in_features ** 0.5)
            self.B = torch.nn.Parameter(torch.zeros(base.out_features, r))

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            return self.base(x) + (x @ self.A.T @ self.B.T) * self.scale

    return LoRALinear


def _layer(name: str) -> int:
    parts = name.split(".")
    return next((int(p) for p in parts if p.isdigit()), -1)


def add_lora(model: Any, targets: Iterable[str] = ("q_proj", "v_proj"), r: int = 8,
             alpha: float = 16.0, min_layer: int = 0) -> list[str]:
    """Wrap every linear whose last name is in `targets` (in decoder layers >= min_layer)."""
    import torch

    cls = lora_class()
    names = [n for n, m in model.named_modules()
             if isinstance(m, torch.nn.Linear) and n.rpartition(".")[2] in tuple(targets)
             and _layer(n) >= min_layer]
    for n in names:
        parent, leaf = _module(model, n)
        setattr(parent, leaf, cls(getattr(parent, leaf), r, alpha))
    return names


def lora_state(model: Any) -> dict[str, Any]:
    return {k: v.detach().contiguous() for k, v in model.state_dict().items()
            if k.endswith(".A") or k.endswith(".B")}


def apply_lora(model: Any, path: str | Path = WEIGHTS) -> dict[str, str]:
    """Add the adapters saved at `path` to `model` (in place); returns the file's metadata."""
    from safetensors import safe_open

    with safe_open(str(path), framework="pt") as f:
        meta = f.metadata() or {}
        tensors = {k: f.get_tensor(k).float() for k in f.keys()}
    add_lora(model, json.loads(meta["targets"]), int(meta["r"]), float(meta["alpha"]),
             int(meta.get("min_layer", "0")))
    missing = [k for k in lora_state(model) if k not in tensors]
    if missing:
        raise ValueError(f"{path}: adapter tensors missing for {missing[:3]}…")
    model.load_state_dict(tensors, strict=False)
    model.eval()
    return meta
