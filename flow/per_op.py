"""`PerOpFlow`: a flow predictor per operation, chosen by the query's op.

A specialist checkpoint can answer the ops it is better at while one general model answers the rest:

    --flow per_op:cut=flow/weights/cut_guided.safetensors                     # the rest: `diffusion`
    --flow per_op:default=runs/p.safetensors,hang_on=keypoint,cut=runs/c.safetensors

Each route is a flow name or a checkpoint path (its own embedded config), optionally with options of its
own after `@` (commas separate the routes):

    --flow per_op:cut=runs/c.safetensors@guidance=1.2@n_samples=8,hang_on=keypoint

Members are built on the first query of their op, so a run loads only what its plan uses. The shipped `diffusion`
flow is itself one of these: the general checkpoint for every op, the cut checkpoint with target guidance for
cut and the hang_on specialist for hang_on (`SHIPPED_ROUTES`; docs/flow-model.md). Every predictor option given to the shipped flow
(`diffusion:n_samples=8`) goes to each of its members.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from bridgeact.flow.base import (SHIPPED_CHECKPOINT, FlowPredictor, FlowQuery, make_flow, missing_checkpoint, parse_route,
                       unknown_options)
from bridgeact.spec.ops import AFFORDANCES

# the shipped default: SHIPPED_CHECKPOINT (the general flow) for every op but these; cut: the cut model
# trained with target dropout, its embedded config target guidance w 1.4, M 8; hang_on: the hang_on
# specialist, its embedded config the medoid of M 4 samples
SHIPPED_ROUTES = {"cut": SHIPPED_CHECKPOINT.parent / "cut_guided.safetensors",
                  "hang_on": SHIPPED_CHECKPOINT.parent / "hang_on_specialist.safetensors"}


class PerOpFlow(FlowPredictor):
    name = "per_op"

    extra_options = tuple(AFFORDANCES)  # op=NAME_OR_PATH routes, besides `default`

    def __init__(self, default: str = "diffusion", _member_options: dict[str, Any] | None = None,
                 **routes: str) -> None:
        bad = sorted(set(routes) - set(AFFORDANCES))
        if bad:
            raise ValueError(f"per_op: `{bad[0]}` is not an op; routes are op=NAME_OR_PATH for ops "
                             f"{', '.join(AFFORDANCES)} (and default=NAME_OR_PATH)")
        for op, route in [("default", default), *routes.items()]:
            check_route(op, route)
        self.default_spec, self.routes = str(default), {op: str(s) for op, s in routes.items()}
        self.member_options = dict(_member_options or {})
        self._members: dict[str, FlowPredictor] = {}
        self._num_threads: int | None = None
        head = self._member(self.default_spec)  # the interface attributes come from the default member
        self.horizon, self.dt_s = head.horizon, head.dt_s
        self.closed_loop_replans = head.closed_loop_replans

    def _member(self, route: str) -> FlowPredictor:
        if route not in self._members:
            spec, own = parse_route(route)  # the route's own options win over those given to per_op
            f = make_flow(spec, **{**self.member_options, **own})
            if self._num_threads is not None and hasattr(f, "num_threads"):
                f.num_threads = self._num_threads
            self._members[route] = f
        return self._members[route]

    def spec_for(self, op: str) -> str:
        """The flow name or checkpoint that answers `op`."""
        return self.routes.get(op, self.default_spec)

    def for_op(self, op: str) -> FlowPredictor:
        return self._member(self.spec_for(op)).for_op(op)

    @property
    def num_threads(self) -> int | None:  # torch intra-op threads of every member (runtime sets 1)
        return self._num_threads

    @num_threads.setter
    def num_threads(self, n: int | None) -> None:
        self._num_threads = n
        for f in self._members.values():
            if hasattr(f, "num_threads"):
                f.num_threads = n

    def predict(self, query: FlowQuery, seed: int = 0) -> np.ndarray:  # (Nq, T, 3)
        return self.for_op(query.op).predict(query, seed)


def check_route(op: str, route: Any) -> None:
    """ValueError naming what is wrong with the route `op=route` (`NAME_OR_PATH[@key=value...]`)."""
    if not isinstance(route, str) or not route:
        raise ValueError(f"per_op: each route must be a flow name or checkpoint path, got {route!r}")
    spec, own = parse_route(route)
    if missing_checkpoint(spec):
        raise ValueError(f"per_op: route {op}={route}: checkpoint {spec} does not exist")
    wrong = unknown_options(spec, own) if own else None
    if wrong:
        raise ValueError(f"per_op: route {op}={route}: {wrong}")


def shipped_flow(**member_options: Any) -> PerOpFlow:
    """The default learned flow (`--flow diffusion`): the general checkpoint, with the guided cut model for cut and
    the hang_on specialist for hang_on."""
    return PerOpFlow(str(SHIPPED_CHECKPOINT), _member_options=member_options,
                     **{op: str(p) for op, p in SHIPPED_ROUTES.items()})
