"""observe_region_near: the grounder sees only the pixels within the radius of the given point."""
from types import SimpleNamespace

import numpy as np

from bridgeact.grounding.base import Observation
from bridgeact.skills.behaviours import observe_region_near


def test_observe_region_near_crops_the_view_to_the_radius():
    H, W = 48, 64
    K = np.array([[60.0, 0, W / 2], [0, 60.0, H / 2], [0, 0, 1.0]])
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # looking straight down from 1 m over the origin
    T[:3, 3] = [0.0, 0.0, 1.0]
    obs = Observation(rgb=np.zeros((H, W, 3), np.uint8), depth=np.ones((H, W), np.float32), K=K, T_world_cam=T)
    seen = {}

    def ground(o, oid, text):
        seen["pts"] = o.points()[0]
        return SimpleNamespace(points=seen["pts"])

    ctx = SimpleNamespace(robot=SimpleNamespace(observe=lambda: obs), grounder=SimpleNamespace(ground=ground),
                          text=lambda oid: oid)
    observe_region_near(ctx, "cup", np.array([0.1, 0.05]), 0.08)
    d = np.linalg.norm(seen["pts"][:, :2] - [0.1, 0.05], axis=1)
    assert len(d) > 20 and d.max() <= 0.08 + 1e-6
    assert len(obs.points()[0]) == H * W  # the observation itself is left whole


def test_the_oracle_grounds_a_frame_cut_from_one_the_interface_took():
    """The privileged segmentation channel knows a frame derived from one it saw (the oracle column of
    a place's after-release check); a frame it never saw stays unknown."""
    import pytest

    from bridgeact.grounding.base import GroundingError
    from bridgeact.runtime.interface import Segmentation

    H, W = 4, 5
    obs = Observation(rgb=np.zeros((H, W, 3), np.uint8), depth=np.ones((H, W), np.float32), K=np.eye(3),
                      T_world_cam=np.eye(4))
    seg = np.zeros((H, W), np.int32)
    channel = Segmentation()
    channel.keep(obs, seg, {0: "cup"})
    from dataclasses import replace

    cut = replace(obs, depth=np.full((H, W), np.nan, np.float32), derived_from=obs)
    assert channel(cut)[1] == {0: "cup"}
    with pytest.raises(GroundingError):
        channel(replace(obs, depth=obs.depth.copy()))
