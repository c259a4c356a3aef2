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
