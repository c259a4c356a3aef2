"""The verifier's type check: a best candidate that does not look like the phrase's type is not found,
and a rival that does not is no rival."""
import numpy as np
import pytest

from bridgeact.grounding.base import Region
from bridgeact.grounding.verify import VerifyConfig, verify


def _region(*cands):
    pts = np.random.default_rng(0).uniform([0.5, 0.0, 0.0], [0.55, 0.05, 0.08], (50, 3)).astype(np.float32)
    info = {"accept": 0.5, "candidates": [{"score": s, "type_score": t, "centroid": [0.5, 0.0, 0.04]}
                                          for s, t in cands]}
    return Region("cup", None, pts, np.ones_like(pts), np.zeros((4, 4), bool), info=info)


def test_best_candidate_of_another_type_is_not_found():
    v = verify(_region((0.99, 0.01)), "cup")
    assert not v.ok and v.reason == "not_found" and "type score" in v.message
    assert verify(_region((0.99, 0.01)), "cup", cfg=VerifyConfig(min_type_score=0.0)).ok


def test_rival_must_look_like_the_type():
    assert verify(_region((0.99, 0.9), (0.95, 0.02)), "cup").ok
    v = verify(_region((0.99, 0.9), (0.95, 0.8)), "cup")
    assert v.reason == "ambiguous" and v.scores[:2] == [0.99, 0.95]


def test_no_type_score_passes():
    assert verify(_region((0.99, None)), "cup").ok


def test_min_type_score_validates():
    with pytest.raises(ValueError, match="`min_type_score` must be in"):
        VerifyConfig(min_type_score=1.0)


def test_a_lookalike_of_the_same_colour_is_ambiguous():
    r = _region((0.99, 0.9))
    r.info["candidates"][0]["colour_de"] = 12.0
    r.info["lookalikes"] = [{"type_score": 0.6, "colour_de": 14.0, "centroid": [0.6, 0.2, 0.04]}]
    v = verify(r, "cup")
    assert v.reason == "ambiguous" and "lookalike" in v.message
    r.info["lookalikes"][0]["colour_de"] = 40.0  # another colour: no rival
    assert verify(r, "cup").ok
    r.info["lookalikes"][0].update(colour_de=14.0, type_score=0.1)  # does not look like a cup enough
    assert verify(r, "cup").ok
