"""Which clips show the motion *back* after an op's act — the part the runtime does not learn.

A demonstration of pour tilts the cup over the target, holds it, and turns it back upright. Cut
into 1.5 s clips, the way back looks, from one frame, like the way there: a half-tilted cup is as
often turning back as tilting on (on data/g8 train, 387 of the 888 pour clips turn back). A model
trained on both predicts their mean — a cup that hardly turns (issue 6). The runtime never asks
for the way back: after the flow's tilt, the step's retreat turns the cup upright itself. So these
clips can be left out of training (`train.drop_return_ops=pour`).

Rule, from each clip's own points (no simulator state):
- pour: the tool rows turn > `min_turn_deg` over the clip, about an axis whose horizontal part
  points against z × d (d: horizontal direction from the tool's centre to the target's, frame 0) —
  tipping the opening away from the target.
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np
from scipy.spatial.transform import Rotation

RETURN_OPS = ("pour",)  # ops with a rule below


def _rotvec(tool_flow: np.ndarray) -> np.ndarray:
    """tool_flow (Nt, T, 3) → rotation vector (3,) of the rigid fit, first → last frame (world axes)."""
    from bridgeact.geometry.rigid import kabsch_batched as kabsch

    R, _ = kabsch(tool_flow[:, 0].astype(np.float64), tool_flow[:, -1].astype(np.float64))
    return Rotation.from_matrix(R).as_rotvec()


def pour_turns_back(tool_flow: np.ndarray, target0: np.ndarray, min_turn_deg: float = 5.0) -> bool:
    """tool_flow (Nt, T, 3), target0 (Ng, 3) frame-0 target points → does the clip tip the held
    container away from the target (turning back upright)?"""
    if len(tool_flow) < 3:
        return False
    rv = _rotvec(tool_flow)
    if np.degrees(np.linalg.norm(rv)) <= min_turn_deg:
        return False
    d = target0[:, :2].mean(0) - tool_flow[:, 0, :2].mean(0)
    if np.linalg.norm(d) < 1e-6:
        return False
    forward = np.array([-d[1], d[0]]) / np.linalg.norm(d)  # z × d, horizontal: tips the opening toward d
    return bool(rv[:2] @ forward < 0)


def dataset_return_clips(ds: Any, which: Sequence[str] = RETURN_OPS) -> np.ndarray:
    """(N,) bool over a FlowDataset split or a list of sample dicts: the clips of `which` ops that show
    the way back (rules in the module docstring). Only those ops' clips are read in full."""
    ops = ds.ops() if hasattr(ds, "ops") else [str(s["op"]) for s in ds]
    out = np.zeros(len(ops), bool)
    for i, o in enumerate(ops):
        if o in which and o in RETURN_OPS:
            s = ds[i]
            f, nt = np.asarray(s["flow"]), len(s["tool"])  # (Nq, T, 3), the first nt rows the tool's
            out[i] = pour_turns_back(f[:nt], f[nt:, 0])
    return out
