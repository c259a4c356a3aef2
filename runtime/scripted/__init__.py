"""Policy `scripted`: the privileged demonstrator (docs/contracts.md §3).

Reads simulator state (object poses, part frames, joint states) and performs
each op of the canonical plan with one script per op (runtime/scripted/<op>.py),
parameterised by the embodiment: `franka` (the arm, through IK) or `hand` (a
floating two-finger hand: the data engine's "human" demonstrations). Every
motion goes through the same Ruckig PoseController. Registered in
runtime/policies.py as "scripted" → `build_scripted_tree`.
"""
from __future__ import annotations

import importlib

import py_trees

from bridgeact.runtime.scripted.core import EMBODIMENTS, ScriptBehaviour, ScriptContext
from bridgeact.spec import Step

OP_MODULES = {"grasp": "grasp", "pickup": "pickup", "place": "place", "open": "open", "close": "close",
              "push": "push", "pull": "pull", "pour": "pour", "press": "press", "hang_on": "hang_on",
              "cut": "cut"}


def op_script(op: str):
    if op not in OP_MODULES:
        raise NotImplementedError(f"the scripted policy has no script for op `{op}`")
    return importlib.import_module(f"bridgeact.runtime.scripted.{OP_MODULES[op]}").script


def build_scripted_tree(ctx, steps: list[Step], world, embodiment: str | None = None):
    """(ctx, steps, world) → Sequence of one ScriptBehaviour per step.

    `embodiment`: "franka" (default) or "hand" (the executor passes
    `RunOptions.embodiment`). With "hand" the world's Franka
    is replaced by the floating hand before anything moves.
    """
    emb = embodiment or "franka"
    if emb not in EMBODIMENTS:
        raise ValueError(f"unknown embodiment `{emb}`; known: {', '.join(EMBODIMENTS)}")
    if emb == "hand" and not hasattr(world, "hand"):
        from bridgeact.runtime.hand import install_hand

        install_hand(world)
    sc = ScriptContext(world=world, robot=ctx.robot, emb=EMBODIMENTS[emb], steps=list(steps))
    children = []
    for i, s in enumerate(steps):
        what = f"{s.tool} → {s.target}" if s.tool else s.target
        children.append(ScriptBehaviour(f"{i}: {s.op} {what} [{emb}]", sc, op_script(s.op), s, i))
    root = py_trees.composites.Sequence(name=f"plan (scripted, {emb})", memory=True, children=children)
    root.script_context = sc
    return root


def build_scripted_hand_tree(ctx, steps: list[Step], world):
    return build_scripted_tree(ctx, steps, world, embodiment="hand")
