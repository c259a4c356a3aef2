import numpy as np
import pytest

from flow.base import FlowQuery, make_flow
from skills.registry import OPS


def _query(op, **params):
    rng = np.random.default_rng(0)
    tool = rng.normal([0.5, -0.1, 0.2], 0.01, (96, 3))
    target = rng.normal([0.55, 0.1, 0.04], 0.02, (32, 3))
    scene = np.concatenate([rng.normal(0.5, 0.2, (256, 3)), rng.random((256, 3))], axis=1)
    return FlowQuery(scene=scene, tool=tool, target=target, text=op, op=op, params=params)


@pytest.mark.parametrize("op", OPS)
def test_every_op_gives_a_well_formed_flow(op):
    q = _query(op)
    f = make_flow("keypoint").predict(q)
    assert f.shape == (128, 4, 3) and np.isfinite(f).all()
    np.testing.assert_allclose(f[:, 0], q.queries, atol=1e-6)


def test_pickup_lifts_everything_by_height():
    f = make_flow("keypoint").predict(_query("pickup", height_m=0.2))
    np.testing.assert_allclose(f[:, -1, 2] - f[:, 0, 2], 0.2, atol=1e-6)


def test_place_ends_above_the_target_centre():
    q = _query("place")
    f = make_flow("keypoint").predict(q)
    end = f[:96, -1]
    assert np.linalg.norm(end.mean(0)[:2] - q.target.mean(0)[:2]) < 1e-6
    assert end[:, 2].min() == pytest.approx(np.percentile(q.target[:, 2], 95) + 0.012, abs=1e-5)
    assert (f[96:] == f[96:, :1]).all()  # the support does not move


def test_unknown_flow_name():
    with pytest.raises(KeyError, match="keypoint"):
        make_flow("nope")
