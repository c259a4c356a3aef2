"""The behaviour tree in a Rerun recording: the `Tracer`'s tree half (runtime/trace.py).

Per node, an entity under /bt/<root>/<child>/… holds a status scalar (INVALID=0, RUNNING=1, SUCCESS=2,
FAILURE=-1), buffered and sent in columns every `_SCALAR_FLUSH_TICKS` ticks, and on every status transition
a TextLog and a StateChange (the blueprint's state timeline); /bt_text holds the whole tree as text.
"""
from __future__ import annotations

import re
from typing import TYPE_CHECKING, Any

import numpy as np

from bridgeact.runtime.trace_layout import STATUS_COLOR

if TYPE_CHECKING:  # pragma: no cover
    import py_trees

_UNSAFE = re.compile(r"[^A-Za-z0-9_\-.]+")

#: Scalar value logged for each py_trees status name.
STATUS_VALUE = {"INVALID": 0.0, "RUNNING": 1.0, "SUCCESS": 2.0, "FAILURE": -1.0}

# Flush buffered per-node status scalars (columnar send) every this many ticks.
_SCALAR_FLUSH_TICKS = 50
# Tree text re-rendered for feedback-message-only changes at most this often (ticks).
_TEXT_MIN_TICKS = 5


def sanitize_part(name: str) -> str:
    """One readable entity-path part: runs of unsafe characters become '_'."""
    part = _UNSAFE.sub("_", str(name)).strip("_") or "node"
    if part in (".", ".."):
        part = "node"
    return part


def _status_name(node: Any) -> str:
    status = getattr(node, "status", None)
    return getattr(status, "name", str(status))


class _NodeState:
    __slots__ = ("entity", "status", "ticks", "times", "values")

    def __init__(self, entity: str) -> None:
        self.entity = entity
        self.status = "INVALID"
        self.ticks: list[int] = []
        self.times: list[float] = []
        self.values: list[float] = []


class TreeTrace:
    """The tree-logging methods of `Tracer` (which sets `_rr`, `_rec`, `_nodes`, `_used_paths`, the tree
    signatures, `_gripper`, `tick` and `sim_time_s`)."""

    def _node_state(self, node: Any, parent_entity: str) -> _NodeState:
        key = getattr(node, "id", None) or id(node)
        st = self._nodes.get(key)
        if st is None:
            base = f"{parent_entity}/{sanitize_part(node.name)}"
            entity, k = base, 1
            while entity in self._used_paths:
                entity = f"{base}_{k}"
                k += 1
            self._used_paths.add(entity)
            st = self._nodes[key] = _NodeState(entity)
        return st

    def log_tree(self, root: "py_trees.behaviour.Behaviour") -> None:
        """Call once per tick, after ``root.tick_once()``."""
        if not self.enabled or self._closed:
            return
        rr, rec = self._rr, self._rec
        tick, t = self.tick, self.sim_time_s
        sig: list[tuple] = []
        stack = [(root, "/bt")]
        while stack:
            node, parent_entity = stack.pop()
            st = self._node_state(node, parent_entity)
            status = _status_name(node)
            msg = str(getattr(node, "feedback_message", "") or "")
            sig.append((st.entity, status, msg))
            if status != st.status:
                text = f"{st.status} → {status}" + (f": {msg}" if msg else "")
                state = status if status in STATUS_COLOR else ""  # "": the lane ends (INVALID)
                rec.log(st.entity, rr.TextLog(text, level="WARN" if status == "FAILURE" else "INFO"),
                        rr.StateChange(state=[state]))
            if status != "INVALID" or st.status != "INVALID":
                # every tick while not INVALID, plus one 0 when the node goes INVALID
                st.ticks.append(tick)
                st.times.append(t)
                st.values.append(STATUS_VALUE.get(status, 0.0))
            st.status = status
            children = getattr(node, "children", None) or []
            stack.extend((c, st.entity) for c in reversed(children))
        sig_t = tuple(sig)
        if sig_t != self._tree_sig:
            # A status/structure change re-renders at once; a change of feedback messages
            # only is re-rendered at most every _TEXT_MIN_TICKS ticks (and at close).
            status_sig = tuple(x[:2] for x in sig_t)
            if (status_sig != self._tree_status_sig or self._text_tick is None
                    or tick - self._text_tick >= _TEXT_MIN_TICKS):
                self._log_tree_text(root, sig_t, status_sig)
            else:
                self._text_pending = root
        if tick - self._scalar_flush_tick >= _SCALAR_FLUSH_TICKS:
            self._flush_scalars()

    def _log_tree_text(self, root: Any, sig: tuple, status_sig: tuple) -> None:
        import py_trees

        self._tree_sig, self._tree_status_sig = sig, status_sig
        self._text_tick, self._text_pending = self.tick, None
        text = py_trees.display.unicode_tree(root, show_status=True)
        self._rec.log("/bt_text", self._rr.TextDocument(text, media_type=self._rr.MediaType.TEXT))

    def _flush_scalars(self) -> None:
        rr = self._rr
        for st in self._nodes.values():
            if not st.ticks:
                continue
            self._rec.send_columns(
                st.entity,
                indexes=[rr.TimeColumn("tick", sequence=st.ticks),
                         rr.TimeColumn("sim_time", duration=st.times)],
                columns=rr.Scalars.columns(scalars=np.asarray(st.values, dtype=np.float64)),
            )
            st.ticks, st.times, st.values = [], [], []
        g_ticks, g_times, g_vals = self._gripper
        if g_ticks:
            self._rec.send_columns(
                "/robot/gripper_width",
                indexes=[rr.TimeColumn("tick", sequence=g_ticks),
                         rr.TimeColumn("sim_time", duration=g_times)],
                columns=rr.Scalars.columns(scalars=np.asarray(g_vals, dtype=np.float64)),
            )
            self._gripper = ([], [], [])
        self._scalar_flush_tick = self.tick
