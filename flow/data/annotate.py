"""Step 1 of the data pipeline — task annotation: (op, tool, target) → the textual template the model reads.

`MetadataAnnotator` reads the roles from meta.json (our recordings, or any
dataset with annotations). `VLMAnnotator` is the hook for unannotated videos:
it samples 10 frames uniformly (as the paper does) and hands them to a
user-supplied callable `vlm(frames, prompt) -> {"op", "tool", "target"}`
(e.g. a Qwen-VL wrapper). Single-object tasks get the hand as the tool.
"""
from __future__ import annotations

from typing import Any, Callable

import numpy as np

from bridgeact.flow.base import HAND, task_text  # noqa: F401  (one template for training and run time)
from bridgeact.flow.data.format import Episode
from bridgeact.spec.ops import AFFORDANCES

PROMPT = ("These frames show a person doing one manipulation task. Answer JSON {\"op\": one of "
          + ", ".join(AFFORDANCES) + ", \"tool\": the object held and used on another object or \"hand\" if only "
          "one object is involved, \"target\": the object acted on}.")


class Annotator:
    name = "base"

    def annotate(self, ep: Episode) -> dict[str, Any]:
        """→ {"op", "tool", "target", "text"} for the whole episode."""
        raise NotImplementedError


class MetadataAnnotator(Annotator):
    name = "metadata"

    def annotate(self, ep: Episode) -> dict[str, Any]:
        m = ep.meta
        tool = m["tool"].get("text") or m["tool"].get("type") or HAND
        target = m["target"].get("text") or m["target"].get("type")
        return {"op": m["op"], "tool": tool, "target": target, "text": task_text(m["op"], tool, target),
                "tool_id": m["tool"].get("id", HAND), "target_id": m["target"]["id"]}


class VLMAnnotator(Annotator):
    """Asks `vlm(frames, prompt)` about 10 uniformly sampled frames; falls back to metadata."""

    name = "vlm"

    def __init__(self, vlm: Callable[[list[np.ndarray], str], dict[str, str]], n_frames: int = 10) -> None:
        self.vlm, self.n = vlm, n_frames

    def annotate(self, ep: Episode) -> dict[str, Any]:
        idx = np.linspace(0, ep.n_frames - 1, self.n).round().astype(int)
        ans = self.vlm([ep.rgb(int(i)) for i in idx], PROMPT)
        op = str(ans.get("op", "")).strip().lower().replace(" ", "_")
        if op not in AFFORDANCES:
            return MetadataAnnotator().annotate(ep)
        tool = str(ans.get("tool") or HAND)
        target = str(ans.get("target") or ep.meta["target"].get("text", "object"))
        return {"op": op, "tool": tool, "target": target, "text": task_text(op, tool, target),
                "tool_id": ep.meta["tool"].get("id", HAND), "target_id": ep.meta["target"]["id"]}


ANNOTATORS: dict[str, Callable[..., Annotator]] = {"metadata": MetadataAnnotator, "vlm": VLMAnnotator}


def clip_task(ep: Episode, episode_task: dict[str, Any], t_mid: float) -> dict[str, Any]:
    """The task of the clip centred at t_mid: the recorded step segment covering it (a preparatory
    `grasp` counts as part of the op that follows), else the episode's task."""
    segs = ep.meta.get("segments") or []
    if not segs:
        return episode_task
    i = next((k for k, s in enumerate(segs) if s["t0"] <= t_mid < s["t1"]), len(segs) - 1)
    while i < len(segs) - 1 and segs[i]["op"] == "grasp":
        i += 1
    op = segs[i]["op"]
    if op == "grasp" or op == episode_task["op"]:
        return episode_task
    m = ep.meta
    inst = {v["id"]: v for v in m["instances"].values()}
    target = inst.get(segs[i]["target"], {}).get("text", segs[i]["target"])
    tool = inst.get(segs[i]["tool"], {}).get("text", segs[i]["tool"]) if segs[i].get("tool") else HAND
    return {"op": op, "tool": tool, "target": target, "text": task_text(op, tool, target),
            "tool_id": segs[i].get("tool") or HAND, "target_id": segs[i]["target"]}
