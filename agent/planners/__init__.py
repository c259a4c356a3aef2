"""Planner registry: instruction → validated, canonical plan (docs/contracts.md §2).

Names: `rules` (lexicon baseline), `smollm2` (embedded default, offline),
`hf:<path>` (any local transformers causal LM), `openai:<model>` (an
OpenAI-compatible endpoint from OPENAI_BASE_URL / OPENAI_API_KEY), and ablations. Each is a
`PLANNERS` entry (bridgeact.spec.registry) with its help and default options. Importing this package
is cheap: the entries name their backends lazily, and those import torch/transformers lazily.
"""
from __future__ import annotations

from bridgeact.agent.planners.base import (PLANNERS, Planner, PlannerUnavailable, UnknownPlanner, make_planner,
                                           register_planner)


def _openai(model: str) -> Planner:
    """An OpenAI-compatible endpoint (OPENAI_BASE_URL / OPENAI_API_KEY) serving `model`."""
    from bridgeact.agent.planners.openai_backend import OpenAIConfig, OpenAIError, OpenAIPlanner

    try:
        return OpenAIPlanner(OpenAIConfig(model=model))
    except ValueError as e:
        raise OpenAIError(f"openai:{model[:80]}: {e}") from None


EMBEDDED = "bridgeact.agent.planners.lm:embedded_planner"


def _lora(**kw) -> Planner:
    """The embedded SmolLM2 with the shipped LoRA adapters."""
    from bridgeact.agent.planners.lm import embedded_planner
    from bridgeact.agent.planners.lora import WEIGHTS

    return embedded_planner(adapter=str(WEIGHTS), **kw)


# Weights of the op-head prior, tuned on the corpus dev verbs (benchmarks/planner/tune_head.py).
MIX_WEIGHT = 15.0
LORA_MIX_WEIGHT = 15.0

register_planner("smollm2", _lora, "SmolLM2-135M-Instruct (embedded GGUF) + shipped LoRA adapters + MiniLM op head (default)",
                 defaults={"name": "smollm2", "op_head": True, "head_weight": LORA_MIX_WEIGHT})
register_planner("smollm2-lora", _lora, "SmolLM2 + LoRA adapters alone, no op head (ablation)",
                 defaults={"name": "smollm2-lora"})
register_planner("smollm2-mix", EMBEDDED,
                 "SmolLM2 (no LoRA) + the op head as a soft prior, LM + w·log p_head (ablation)",
                 defaults={"name": "smollm2-mix", "op_head": True, "head_weight": MIX_WEIGHT})
register_planner("smollm2-headpick", EMBEDDED, "the op head picks the op, SmolLM2 (no LoRA) only breaks ties (ablation)",
                 defaults={"name": "smollm2-headpick", "op_head": True, "head_weight": None})
register_planner("smollm2-nohead", EMBEDDED, "SmolLM2 alone chooses among candidates (ablation)",
                 defaults={"name": "smollm2-nohead"})
register_planner("smollm2-pmi", EMBEDDED, "smollm2-nohead with PMI-calibrated scores (ablation)",
                 defaults={"name": "smollm2-pmi", "calibrate": True})
register_planner("smollm2-free", EMBEDDED, "SmolLM2 alone, no verb-lexicon pruning (ablation)",
                 defaults={"name": "smollm2", "verb_constraints": False})
register_planner("minilm", EMBEDDED, "lexicon + the MiniLM op head alone, no causal LM (ablation)",
                 defaults={"name": "minilm", "use_lm": False})
register_planner("rules", "bridgeact.agent.planners.rules:RulesPlanner", "deterministic lexicon parser (baseline)")
register_planner("hf", "bridgeact.agent.planners.lm:hf_planner", "hf:<path> — a local transformers causal LM", prefix=True)
register_planner("openai", _openai, "openai:<model> — OpenAI-compatible endpoint", prefix=True)

__all__ = ["PLANNERS", "Planner", "PlannerUnavailable", "UnknownPlanner", "make_planner", "register_planner"]
