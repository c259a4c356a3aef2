"""The flow predictors' registry (`--flow NAME`): each entry names its predictor lazily, so listing the
names and their help (the CLI's `--help`) imports neither numpy nor torch. `make_flow`
(bridgeact.flow.base) builds one from a flow spec (`NAME[:key=value,...]` or a checkpoint path).
"""
from __future__ import annotations

from typing import Any, Callable

from bridgeact.spec.registry import Registry

FLOWS: Registry[Callable[..., Any]] = Registry("flow")
FLOWS.register("keypoint", "bridgeact.flow.keypoint:KeypointFlow",
               help="the straight-line keypoint baseline (hand-written keypoints per op, no learning)")
FLOWS.register("diffusion", "bridgeact.flow.model.predictor:DiffusionFlow",
               help="the shipped learned flow (flow/weights/bridgeact_flow.safetensors, with cut_guided.safetensors "
                    "for cut and hang_on_specialist.safetensors for hang_on); a checkpoint path (*.safetensors) is "
                    "this model with that checkpoint")
FLOWS.register("per_op", "bridgeact.flow.per_op:PerOpFlow",
               help="a predictor per op: per_op:OP=NAME_OR_PATH[@key=value...],... (default=… for the rest)")


def register_flow(name: str, help: str = "") -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Decorator: register a predictor class or factory under `name` (`--flow name`)."""
    return FLOWS.register(name, help=help)
