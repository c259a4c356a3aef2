"""The state one plan step's behaviours share: what was seen, predicted and reached (`StepState`).

One `StepState` per step of the plan, made by the tree builder and handed to every node of the step's
subtree (its regrasp-and-retry branch included), in place of per-step blackboard keys. The run-wide
facts — what the hand holds (`/held`) and the held object's model (`/held_model`) — stay on the
py-trees blackboard, where every step reads them. Frames: world, metres; poses are T_world_ee (4, 4).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # type hints only
    from bridgeact.geometry.articulation import Door
    from bridgeact.grounding.base import Observation, Region


@dataclass
class StepState:
    index: int  # the step's position in the plan (seeds, event and trace names)
    # seen: the latest grounding of each role and the observation it came from
    tool_region: "Region | None" = None
    target_region: "Region | None" = None
    obs: "Observation | None" = None
    grasps: list[Any] = field(default_factory=list)  # GraspCandidate, best first
    # the step's start (RecordStart): what the post-condition compares against
    T_start: np.ndarray | None = None
    target0: np.ndarray | None = None  # (3,) the target's centroid
    target_top: float = 0.0  # z of its 95th percentile
    target_bottom: float = 0.0  # z of its 3rd percentile
    target_radius: float = 0.0  # its 90th-percentile horizontal radius
    target_points: np.ndarray | None = None  # (M, 3) as first seen (cut's fruit, hang_on's hook)
    support_z: float | None = None  # the support plane's height under the target (cut)
    start_bottom: float | None = None  # pickup: the target's bottom before the lift
    tool_height: float = 0.0  # place: the held tool's tallest seen vertical extent in the step
    T_pre: np.ndarray | None = None  # the pre-contact pose reached (push, press)
    # the current prediction
    flow: np.ndarray | None = None  # (Nq, T, 3), tool rows first
    flow_rows: np.ndarray | None = None  # (Nq,) bool: rows that move rigidly with the hand
    T_flow0: np.ndarray | None = None  # T_world_ee where the prediction started
    run_t0: float = 0.0  # sim time this run of the step made its first prediction
    door: "Door | None" = None  # a hinged door estimated at that prediction (open, close)
    door_t: float | None = None  # the run (`run_t0`) the door estimate belongs to
    # the closed loop
    replans: int = 0  # re-predictions so far in this run of the step
    starts: list[np.ndarray] = field(default_factory=list)  # T_world_ee where each prediction began
    tcp_reached: list[np.ndarray] = field(default_factory=list)  # T_world_ee at the end of each waypoint
    waypoint: int = -1  # index of the waypoint being followed in the current prediction
    blocked: bool = False  # the last waypoint was not reached in time (contact stopped the hand)
    not_yet: str | None = None  # why the post-condition did not hold at the end of the last prediction
    flow_rejected: str | None = None  # why the first prediction was rejected (before its resample)

    @property
    def predictions(self) -> int:
        """Predictions followed in this run of the step (the first and each re-prediction)."""
        return self.replans + 1
