"""The grounding verifier: is a grounded region what the phrase names? A verdict with a reason.

  not_found         the grounder found nothing the phrase names (GroundingError), its best
                    candidate scores below the grounder's acceptance (`info["accept"]`), or the best
                    candidate does not look like the phrase's type: its `type_score` (the grounder's
                    score for "the <type>" alone, where it reports one) is below `min_type_score` —
                    "the green bottle" answered by a green mug
  ambiguous         a second candidate object also scores at or above the acceptance and at least
                    `rival_share` of the best, and passes the type check too: the phrase fits two objects
                    (both scores and centroids are in the verdict); or a lookalike the grounder reports
                    (`info["lookalikes"]`: an object outside the candidates whose "the <type>" score is
                    at least `lookalike_type_score`) whose colour is as near the phrase's colour as the
                    best candidate's, within `lookalike_colour_de` (ΔE) — two cups of one colour, one
                    of them much smaller than the description led the grounder to expect (both scores and
                    centroids are in the verdict)
  part_recovered    the part was not found, the region is the whole object — the one recovery
                    (the verdict passes, and says so)
  implausible_size  the region is far bigger than its type can be (catalogue sizes,
                    `bridgeact.spec.TYPE_SIZES`, times `size_ratio` plus `slack_m`): a merged cluster,
                    a piece of furniture answering for a cup
  ok

A grounder reports its candidates in `Region.info["candidates"]` (best first, each with `score`,
`points`, `centroid`) on its own score scale, and its acceptance in `info["accept"]`; a grounder that
reports none passes the ambiguity check. `ground_verified` runs one grounding and its check; the Ground
behaviour re-observes once after a failed check, then fails the step with the verdict's reason.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from bridgeact.grounding.base import Grounder, GroundingError, Observation, Region
from bridgeact.spec import TYPE_SIZES

REASONS = ("ok", "part_recovered", "not_found", "ambiguous", "implausible_size")


@dataclass
class Verdict:
    ok: bool
    reason: str  # one of REASONS
    message: str
    scores: list[float] = field(default_factory=list)  # the candidates' scores, best first
    centroids: list[list[float]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class VerifyConfig:
    size_ratio: float = 2.5
    slack_m: float = 0.04
    default_accept: float = 0.5
    rival_share: float = 0.8
    min_type_score: float = 0.1
    lookalike_type_score: float = 0.3
    lookalike_colour_de: float = 5.0

    def __post_init__(self) -> None:
        if self.size_ratio < 1:
            raise ValueError(f"`size_ratio` must be >= 1, got {self.size_ratio}")
        if self.slack_m < 0:
            raise ValueError(f"`slack_m` must be >= 0, got {self.slack_m}")
        if not 0 < self.rival_share <= 1:
            raise ValueError(f"`rival_share` must be in (0, 1], got {self.rival_share}")
        if not 0 <= self.min_type_score < 1:
            raise ValueError(f"`min_type_score` must be in [0, 1), got {self.min_type_score}")
        if not 0 < self.lookalike_type_score <= 1:
            raise ValueError(f"`lookalike_type_score` must be in (0, 1], got {self.lookalike_type_score}")


def type_extent(type_: str) -> tuple[float, float]:
    """(height, horizontal half-diagonal) of a type's catalogue size, m. Articulated furniture may
    stand open: its door or drawer adds its own height in front."""
    s = TYPE_SIZES[type_]
    h = s.get("height", s.get("z", 2 * s.get("radius", 0.04)))
    if "radius" in s:
        r = s["radius"] + s.get("handle", 0.0)
    elif "length" in s:
        r = s["length"] / 2
    elif type_ == "hook":
        r = s["peg_length"]
    else:
        r = 0.5 * float(np.hypot(s.get("x", 0.05), s.get("y", 0.05)))
    if type_ in ("oven", "cabinet", "drawer"):
        r += h
    return float(h), float(r)


def verify(region: Region, type_: str | None = None, part: str | None = None,
           cfg: VerifyConfig = VerifyConfig()) -> Verdict:
    """The verdict on one grounded region (see the module docstring)."""
    cands = region.info.get("candidates") or []
    accept = float(region.info.get("accept", cfg.default_accept))
    scores = [round(float(c["score"]), 3) for c in cands]
    cents = [list(c.get("centroid", [])) for c in cands]
    if cands and scores[0] < accept:
        return Verdict(False, "not_found", f"best candidate scores {scores[0]:.2f} < {accept:.2f}", scores, cents)
    looks = [c.get("type_score") is None or float(c["type_score"]) >= cfg.min_type_score for c in cands]
    if cands and not looks[0]:
        return Verdict(False, "not_found", f"the best candidate does not look like the phrase's type "
                       f"(type score {float(cands[0]['type_score']):.2f} < {cfg.min_type_score:.2f})", scores, cents)
    rivals = [i for i in range(1, len(cands)) if looks[i] and scores[i] >= accept
              and scores[i] >= cfg.rival_share * scores[0]]
    if rivals:
        pair = [0, rivals[0]]
        where = "; ".join(f"{scores[i]:.2f} at ({', '.join(f'{x:.2f}' for x in cents[i][:2])})" for i in pair)
        return Verdict(False, "ambiguous", f"two objects fit the phrase: {where}", scores, cents)
    look = _lookalike(region, cfg)
    if cands and look is not None:
        return Verdict(False, "ambiguous", f"another object looks like the phrase too: {scores[0]:.2f} at "
                       f"({', '.join(f'{x:.2f}' for x in cents[0][:2])}); a lookalike (type score "
                       f"{look['type_score']:.2f}) at ({', '.join(f'{x:.2f}' for x in look['centroid'][:2])})",
                       scores, cents + [list(look["centroid"])])
    if type_ is not None and type_ in TYPE_SIZES and not (part and not region.recovered) and len(region.points):
        h_max, r_max = type_extent(type_)
        p = region.points
        h = float(np.ptp(p[:, 2]))
        r = 0.5 * float(np.hypot(*np.ptp(p[:, :2], axis=0)))
        if h > cfg.size_ratio * h_max + cfg.slack_m or r > cfg.size_ratio * r_max + cfg.slack_m:
            return Verdict(False, "implausible_size",
                           f"the region is {h:.2f} m tall and {2 * r:.2f} m across; a {type_} is at most "
                           f"{h_max:.2f} m tall and {2 * r_max:.2f} m across", scores, cents)
    if part and region.recovered:
        return Verdict(True, "part_recovered", f"`{part}` not found; the whole object instead", scores, cents)
    return Verdict(True, "ok", "", scores, cents)


def _lookalike(region: Region, cfg: VerifyConfig) -> dict[str, Any] | None:
    """The first lookalike (see the module docstring) that makes the phrase ambiguous, or None."""
    cands = region.info.get("candidates") or []
    best_de = cands[0].get("colour_de") if cands else None
    for look in region.info.get("lookalikes") or []:
        if float(look["type_score"]) < cfg.lookalike_type_score:
            continue
        if best_de is None or look.get("colour_de") is None or look["colour_de"] <= best_de + cfg.lookalike_colour_de:
            return look
    return None


def ground_verified(grounder: Grounder, obs: Observation, object_id: str, text: str, part: str | None = None,
                    type_: str | None = None, cfg: VerifyConfig = VerifyConfig()) -> tuple[Region | None, Verdict]:
    """One grounding and its verdict; a GroundingError is the verdict `not_found`, never raised."""
    try:
        region = grounder.ground(obs, object_id, text, part)
    except GroundingError as e:
        return None, Verdict(False, "not_found", str(e))
    return region, verify(region, type_, part, cfg)
