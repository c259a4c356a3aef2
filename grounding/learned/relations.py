"""Relational phrases resolved by geometry over the candidates the grounding model accepts.

"the red cup on the left" → the description "the red cup" and the relation `left`; the model finds
every object the description fits (its candidates), and the relation picks the extreme one among them
by the candidates' own points — their centroids (robot frame: x forward, y left, the base at the
origin) or their size. "the mug next to the white plate" → the description "the mug", the relation
`next_to` and the reference phrase "the white plate", grounded on its own; the candidate nearest the
reference's centroid wins.

  left / right        largest / smallest centroid y
  front / back        smallest / largest centroid x ("in front", "closest to you", "at the back")
  nearest / farthest  smallest / largest horizontal distance from the robot base ("… to the robot")
  bigger / smaller    largest / smallest volume of the points' box in their principal axes
  next_to             smallest horizontal distance from the reference's centroid

Each candidate's score becomes its description score times how far it is from tying the extreme one
(1 for the extreme, 0 from a gap of `tie_m` — or `tie_log_size` in log volume — on): the verifier
flags two candidates that the relation cannot tell apart as ambiguous and passes the rest.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from bridgeact.grounding.learned.phrases import RELATIONS  # the relation kinds the phrase generator writes


# Phrase endings that carry a relation, longest first within each relation.
_SUFFIXES: tuple[tuple[str, str], ...] = (
    ("nearest to the robot", "nearest"), ("closest to the robot", "nearest"),
    ("farthest from the robot", "farthest"), ("furthest from the robot", "farthest"),
    ("farthest away", "farthest"), ("furthest away", "farthest"),
    ("closest to you", "front"), ("nearest to you", "front"), ("in the front", "front"), ("at the front", "front"),
    ("in front", "front"), ("furthest from you", "back"), ("farthest from you", "back"),
    ("at the back", "back"), ("in the back", "back"),
    ("on the left", "left"), ("to the left", "left"), ("on the right", "right"), ("to the right", "right"),
)
# Adjectives that carry a relation ("the leftmost cup", "the bigger bowl").
_ADJECTIVES: dict[str, str] = {
    "leftmost": "left", "rightmost": "right", "frontmost": "front", "backmost": "back",
    "bigger": "bigger", "larger": "bigger", "biggest": "bigger", "largest": "bigger",
    "smaller": "smaller", "smallest": "smaller", "little": "smaller", "tiny": "smaller",
}
_NEXT_TO = re.compile(r"^(.+?)\s+(?:next to|beside|near|close to|by)\s+(.+)$")


@dataclass(frozen=True)
class RelationalPhrase:
    base: str  # the description without its relation words ("the red cup")
    relation: str | None  # one of RELATIONS, None for a phrase without one
    reference: str | None = None  # next_to: the reference object's phrase ("the white plate")


@dataclass(frozen=True)
class RelationConfig:
    tie_m: float = 0.02  # position gap at which a second candidate no longer ties the extreme one
    tie_log_size: float = 0.15  # the same for bigger/smaller, in log volume

    def __post_init__(self) -> None:
        if self.tie_m <= 0:
            raise ValueError(f"`tie_m` must be > 0, got {self.tie_m}")
        if self.tie_log_size <= 0:
            raise ValueError(f"`tie_log_size` must be > 0, got {self.tie_log_size}")


def _has_noun(words: list[str]) -> bool:
    return any(w not in ("the", "a", "an", "one") for w in words)


def parse_relation(text: str) -> RelationalPhrase:
    """Split a phrase into its description, relation and reference (see the module docstring)."""
    t = " ".join(re.findall(r"[a-z]+", text.lower()))
    for suffix, rel in _SUFFIXES:
        if t.endswith(" " + suffix) and _has_noun(t[: -len(suffix)].split()):
            return RelationalPhrase(t[: -len(suffix) - 1], rel)
    words = t.split()
    adj = [i for i, w in enumerate(words) if w in _ADJECTIVES]
    if adj and _has_noun(words[:adj[0]] + words[adj[0] + 1:]):
        i = adj[0]
        return RelationalPhrase(" ".join(words[:i] + words[i + 1:]), _ADJECTIVES[words[i]])
    m = _NEXT_TO.match(t)
    if m and _has_noun(m.group(1).split()) and _has_noun(m.group(2).split()):
        return RelationalPhrase(m.group(1), "next_to", m.group(2))
    return RelationalPhrase(t, None)


def log_volume(points: np.ndarray) -> float:
    """log of the volume (m³) of the box of `points` (N, 3) in its horizontal principal axes."""
    xy = points[:, :2] - points[:, :2].mean(0)
    if len(xy) >= 3:
        _, vecs = np.linalg.eigh(np.cov(xy.T))
        xy = xy @ vecs
    ext = np.ptp(xy, axis=0) if len(xy) else np.zeros(2)
    h = float(np.ptp(points[:, 2])) if len(points) else 0.0
    return float(np.log(max(ext[0], 1e-3)) + np.log(max(ext[1], 1e-3)) + np.log(max(h, 1e-3)))


def relation_key(points: np.ndarray, relation: str, ref_xy: np.ndarray | None = None) -> float:
    """How far the object of `points` (N, 3) goes along `relation` (larger = more so)."""
    c = points.mean(0)
    if relation == "left":
        return float(c[1])
    if relation == "right":
        return float(-c[1])
    if relation == "front":
        return float(-c[0])
    if relation == "back":
        return float(c[0])
    if relation == "nearest":
        return float(-np.hypot(c[0], c[1]))
    if relation == "farthest":
        return float(np.hypot(c[0], c[1]))
    if relation in ("bigger", "smaller"):
        v = log_volume(points)
        return v if relation == "bigger" else -v
    if relation == "next_to":
        if ref_xy is None:
            raise ValueError("`next_to` needs the reference's centroid")
        return float(-np.hypot(*(c[:2] - ref_xy)))
    raise ValueError(f"`relation` must be one of {', '.join(RELATIONS)}, got {relation!r}")


def resolve(scores: list[float], points: list[np.ndarray], relation: str, ref_xy: np.ndarray | None = None,
            cfg: RelationConfig = RelationConfig()) -> tuple[list[int], list[float]]:
    """Candidates' description scores and points → (their order, extreme first; their relational scores)."""
    keys = np.array([relation_key(p, relation, ref_xy) for p in points])
    best = int(np.argmax(keys))
    tie = cfg.tie_log_size if relation in ("bigger", "smaller") else cfg.tie_m
    fit = np.clip(1.0 - (keys[best] - keys) / tie, 0.0, 1.0)
    rel_scores = [float(s * f) for s, f in zip(scores, fit)]
    rel_scores[best] = float(scores[best])
    order = sorted(range(len(points)), key=lambda i: (i != best, -rel_scores[i]))
    return order, rel_scores
