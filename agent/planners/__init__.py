"""Planner registry: instruction → validated, canonical plan (CONTRACTS §2).

Names: `rules` (lexicon baseline), `smollm2` (embedded default, offline),
`hf:<path>` (any local transformers causal LM), `openai:<model>` (an
OpenAI-compatible endpoint from OPENAI_BASE_URL / OPENAI_API_KEY). Importing
this package is cheap: model backends import torch/transformers lazily.
"""
from __future__ import annotations

from agent.planners.base import (PLANNERS, PREFIXES, Planner, UnknownPlanner, make_planner,
                                 register_planner)


def _rules(arg: str) -> Planner:
    from agent.planners.rules import RulesPlanner

    return RulesPlanner()


def _smollm2(arg: str) -> Planner:
    from agent.planners.lm import embedded_planner

    return embedded_planner("smollm2")


def _smollm2_free(arg: str) -> Planner:
    from agent.planners.lm import embedded_planner

    return embedded_planner("smollm2", verb_constraints=False)


def _hf(arg: str) -> Planner:
    from agent.planners.lm import hf_planner

    return hf_planner(arg)


def _openai(arg: str) -> Planner:
    from agent.planners.openai_backend import OpenAIPlanner, OpenAIConfig

    return OpenAIPlanner(OpenAIConfig(model=arg))


register_planner("smollm2", _smollm2, "SmolLM2-135M-Instruct (embedded GGUF), constrained choice")
register_planner("smollm2-free", _smollm2_free, "same model, no verb-lexicon pruning (ablation)")
def _smollm2_pmi(arg: str) -> Planner:
    from agent.planners.lm import embedded_planner

    return embedded_planner("smollm2-pmi", calibrate=True)


register_planner("smollm2-pmi", _smollm2_pmi, "smollm2 with PMI-calibrated scores (ablation)")
register_planner("rules", _rules, "deterministic lexicon parser (baseline)")
register_planner("hf", _hf, "hf:<path> — a local transformers causal LM", prefix=True)
register_planner("openai", _openai, "openai:<model> — OpenAI-compatible endpoint", prefix=True)

__all__ = ["PLANNERS", "PREFIXES", "Planner", "UnknownPlanner", "make_planner", "register_planner"]
