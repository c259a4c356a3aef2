"""Policy registry: how a plan becomes a behaviour tree.

Entries name their builder lazily ("module:function"), so the CLI lists the names without importing
anything heavy. A builder is called as `build(ctx, steps, world, embodiment=...)` and returns the plan's
py-trees root (a Sequence of one subtree per step); `world` is the simulator for a policy registered as
privileged and None for every other.

- `affordance` (default): ground → grasp → predict flow → verify → execute → check, seeing only camera
  frames, its own joints and the instruction (docs/runtime.md, "What the policy sees").
- `scripted`: the privileged demonstrator that reads simulator state (the upper bound in every table and
  the data engine's demonstrator).
"""
from __future__ import annotations

from typing import Any, Callable

from bridgeact.spec.registry import Registry

POLICIES: Registry[Callable[..., Any]] = Registry("policy")
POLICIES.register("affordance", "bridgeact.skills.tree:build_affordance_tree",
                  help="camera-only: ground, grasp, predict the flow, verify, execute, check (default)")
POLICIES.register("scripted", "bridgeact.runtime.scripted:build_scripted_tree",
                  help="the privileged demonstrator: reads simulator state (an upper bound)")
PRIVILEGED: set[str] = {"scripted"}  # the policies handed the simulator (`world`)


def register_policy(name: str, target: str | Callable[..., Any], help: str = "", privileged: bool = False) -> None:
    """Add a policy: its builder, or "package.module:function" imported on first use. A `privileged` one
    is handed the simulator; any other gets `world=None`."""
    POLICIES.register(name, target, help=help)
    if privileged:
        PRIVILEGED.add(name)
    else:
        PRIVILEGED.discard(name)


def is_privileged(name: str) -> bool:
    """Whether policy `name` (or an alias of it) may read simulator state."""
    return POLICIES.canonical(name) in PRIVILEGED


def get_policy(name: str) -> Callable[..., Any]:
    """The builder of policy `name`; UnknownName (a KeyError) naming the known ones otherwise."""
    return POLICIES.get(name)
