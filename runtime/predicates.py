"""Success predicates (docs/contracts.md §1), evaluated on simulator state at the end.

Each returns (value, holds): `value` is the measured quantity reported in the
result JSON (metres, degrees, fraction, or 0/1 for booleans).
"""
from __future__ import annotations

from typing import Any, Callable

import numpy as np

from bridgeact.spec import PredicateSpec
from bridgeact.runtime.world import World

Result = tuple[float, bool]


def _dir_vector(direction: Any) -> np.ndarray:
    words = {"toward_robot": [-1, 0, 0], "away_from_robot": [1, 0, 0], "left": [0, 1, 0], "right": [0, -1, 0]}
    v = np.asarray(words.get(direction, direction), dtype=float) if isinstance(direction, str) \
        else np.asarray(direction, dtype=float)
    return v / np.linalg.norm(v)


def lifted(w: World, what: str, min_height_m: float = 0.05) -> Result:
    z = float(w.object_aabb(what)[0][2])
    return z, z >= min_height_m


def _footprint_contains(w: World, support: str, xy: np.ndarray, margin: float = 0.0) -> bool:
    lo, hi = w.object_aabb(support)
    return bool(np.all(xy >= lo[:2] - margin) and np.all(xy <= hi[:2] + margin))


def on(w: World, what: str, support: str) -> Result:
    lo, hi = w.object_aabb(what)
    slo, shi = w.object_aabb(support)
    gap = float(lo[2] - shi[2])
    centre = (lo[:2] + hi[:2]) / 2
    touching = w.contacts(what, w.objects[support].body) > 0
    off_table = w.contacts(what, w.table) == 0
    holds = touching and off_table and _footprint_contains(w, support, centre) and not w.in_gripper(what)
    return gap, bool(holds)


def inside(w: World, what: str, container: str) -> Result:
    """value: the centre's horizontal distance (m) from the container's centre (a drawer: from its
    tray's centre line); holds when the centre is within the container's inner volume (the tray's)."""
    lo, hi = w.object_aabb(what)
    c = (lo + hi) / 2
    b = w.objects[container]
    if "tray" in b.state:
        from bridgeact.runtime.props_state import part_frame

        box, T = b.state["tray"], part_frame(w, container, "drawer")
        loc = T[:3, :3].T @ (c - T[:3, 3])
        holds = box["x"][0] <= loc[0] <= box["x"][1] and abs(loc[1]) <= box["half_y"] and \
            box["z"][0] <= loc[2] <= box["z"][1] + 0.03
        return float(abs(loc[1])), bool(holds)
    clo, chi = w.object_aabb(container)
    r = float(np.linalg.norm(c[:2] - (clo[:2] + chi[:2]) / 2))
    holds = r <= max(b.inner_radius, 0.01) and clo[2] <= c[2] <= chi[2] + 0.01
    return r, bool(holds)


def upright(w: World, what: str, max_tilt_deg: float = 15.0) -> Result:
    z_axis = w.object_pose(what)[:3, 2]
    tilt = float(np.degrees(np.arccos(np.clip(z_axis[2], -1, 1))))
    return tilt, tilt <= max_tilt_deg


def moved(w: World, what: str, direction: Any, min_distance_m: float) -> Result:
    d = w.object_pose(what)[:3, 3] - w.initial_pose[what][:3, 3]
    along = float(d @ _dir_vector(direction))
    return along, along >= min_distance_m


def held(w: World, what: str) -> Result:
    h = w.in_gripper(what)
    return float(h), h


def joint_fraction(w: World, what: str, at_least: float | None = None, at_most: float | None = None) -> Result:
    """value: the articulated joint's position as a fraction of its range (0 closed, 1 open)."""
    from bridgeact.runtime.props_state import joint_fraction_of

    f = joint_fraction_of(w, what)
    holds = (at_least is None or f >= at_least) and (at_most is None or f <= at_most)
    return f, bool(holds)


def fraction_inside(w: World, what: str, container: str, at_least: float) -> Result:
    """value: share of `X.contents` particles whose centre is inside the container's inner volume."""
    from bridgeact.runtime.props_state import particles_inside

    f = particles_inside(w, what.split(".")[0], container)
    return f, f >= at_least


def pressed(w: World, what: str) -> Result:
    """value: deepest cap depression / switch depression (≥ 1 once the switch point was passed)."""
    st = w.objects[what].state
    return st.get("max_depression", 0.0) / st.get("switch_m", 1.0), bool(st.get("pressed", False))


def cut(w: World, what: str) -> Result:
    """value: deepest downward blade pass through the fruit as a fraction of its height."""
    st = w.objects[what].state
    return (1.0 if st.get("cut") else st.get("depth", 0.0)), bool(st.get("cut", False))


def hung(w: World, what: str, on: str) -> Result:
    """value: height (m) of the object's bottom above the table; holds when it touches the
    hook's peg and nothing else carries it (no table, other object or gripper contact)."""
    from bridgeact.runtime.props_state import hung_state

    return hung_state(w, what, on)


PREDICATE_FNS: dict[str, Callable[..., Result]] = {
    "lifted": lifted, "on": on, "inside": inside, "upright": upright, "moved": moved, "held": held,
    "joint_fraction": joint_fraction, "fraction_inside": fraction_inside, "pressed": pressed, "cut": cut,
    "hung": hung,
}


def evaluate(w: World, preds: list[PredicateSpec]) -> list[dict[str, Any]]:
    out = []
    for p in preds:
        fn = PREDICATE_FNS.get(p.predicate)
        if fn is None:
            out.append({**p.to_dict(), "value": None, "holds": False,
                        "error": f"predicate `{p.predicate}` is not implemented in this version"})
            continue
        value, holds = fn(w, **p.args)
        out.append({**p.to_dict(), "value": round(float(value), 4), "holds": bool(holds)})
    return out
