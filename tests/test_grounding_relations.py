"""The relational resolver: phrase parsing and the geometric choice among candidates."""
import numpy as np
import pytest

from bridgeact.grounding.learned.relations import RelationConfig, parse_relation, resolve


@pytest.mark.parametrize("text, base, rel, ref", [
    ("the cup on the left", "the cup", "left", None),
    ("the leftmost red cup", "the red cup", "left", None),
    ("the red cup closest to you", "the red cup", "front", None),
    ("the block nearest to the robot", "the block", "nearest", None),
    ("the block furthest away", "the block", "farthest", None),
    ("the block at the back", "the block", "back", None),
    ("the little bowl", "the bowl", "smaller", None),
    ("the larger plate", "the plate", "bigger", None),
    ("the mug next to the white plate", "the mug", "next_to", "the white plate"),
    ("the cup beside the plate", "the cup", "next_to", "the plate"),
    ("the red cup", "the red cup", None, None),
    ("the thing you hang a mug on", "the thing you hang a mug on", None, None),
    ("the mug with a handle", "the mug with a handle", None, None),
])
def test_parse_relation(text, base, rel, ref):
    r = parse_relation(text)
    assert (r.base, r.relation, r.reference) == (base, rel, ref)


def _box(x, y, s=0.03):
    g = np.stack(np.meshgrid(*[np.linspace(-s, s, 4)] * 3), -1).reshape(-1, 3)
    return g + np.array([x, y, s])


def test_resolve_picks_the_extreme_and_clears_the_others():
    pts = [_box(0.5, -0.1), _box(0.45, 0.2), _box(0.7, 0.0, 0.05)]
    order, scores = resolve([0.9, 0.8, 0.95], pts, "left")
    assert order[0] == 1 and scores[1] == 0.8 and scores[0] == 0.0 and scores[2] == 0.0
    assert resolve([0.9, 0.8, 0.95], pts, "front")[0][0] == 1
    assert resolve([0.9, 0.8, 0.95], pts, "back")[0][0] == 2
    assert resolve([0.9, 0.8, 0.95], pts, "bigger")[0][0] == 2
    assert resolve([0.9, 0.8, 0.95], pts, "next_to", np.array([0.5, -0.05]))[0][0] == 0


def test_resolve_a_tie_keeps_both_scores():
    pts = [_box(0.5, 0.100), _box(0.6, 0.105)]
    order, scores = resolve([0.9, 0.9], pts, "left", cfg=RelationConfig(tie_m=0.02))
    assert order[0] == 1 and scores[0] > 0.5  # 5 mm apart: the verifier sees two


def test_relation_config_validates():
    with pytest.raises(ValueError, match="`tie_m` must be > 0"):
        RelationConfig(tie_m=0)


def test_type_word_is_the_last_catalogue_noun():
    from bridgeact.grounding.learned.grounder import type_word

    assert type_word("the mug with a handle") == "mug"
    assert type_word("the apple") == "apple"
    assert type_word("the thing you cut with") is None
