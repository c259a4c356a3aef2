"""Privileged state of catalogue objects (predicates and the scripted demonstrator only).

Joint fractions, part frames, particle positions and support contacts, read
straight from the simulator.
"""
from __future__ import annotations

import numpy as np

from runtime._pb import p
from runtime.shapes import link_frame


def joint_fraction_of(w, oid: str) -> float:
    """Articulated joint position as a fraction of (closed, open); 0 closed, 1 open."""
    b = w.objects[oid]
    if b.joint is None:
        raise ValueError(f"`{oid}` ({b.spec.type}) has no articulated joint")
    q = p.getJointState(b.body, b.joint, physicsClientId=w.cid)[0]
    lo, hi = b.joint_range
    return float((q - lo) / (hi - lo))


def set_joint_fraction(w, oid: str, f: float) -> None:
    b = w.objects[oid]
    lo, hi = b.joint_range
    p.resetJointState(b.body, b.joint, lo + f * (hi - lo), physicsClientId=w.cid)


def part_frame(w, oid: str, part: str = "body") -> np.ndarray:
    """World pose (4, 4) of a part's link frame (the base link frame for "body")."""
    b = w.objects[oid]
    return link_frame(b.body, b.parts.get(part, -1), w.cid)


def particle_positions(w, oid: str) -> np.ndarray:
    ids = w.objects[oid].state.get("particles", [])
    return np.array([p.getBasePositionAndOrientation(i, physicsClientId=w.cid)[0] for i in ids]).reshape(-1, 3)


def particles_inside(w, oid: str, container: str) -> float:
    from runtime.props import contains

    pts = particle_positions(w, oid)
    if len(pts) == 0:
        return 0.0
    return float(contains(w.objects[container], pts, w.cid).mean())


def _touching(w, body_a: int, body_b: int, link_b: int | None = None) -> bool:
    kw = {} if link_b is None else {"linkIndexB": link_b}
    return len(p.getContactPoints(body_a, body_b, physicsClientId=w.cid, **kw)) > 0


def hung_state(w, what: str, on: str) -> tuple[float, bool]:
    b, hook = w.objects[what], w.objects[on]
    lo = float(p.getAABB(b.body, -1, physicsClientId=w.cid)[0][2])
    for link in range(p.getNumJoints(b.body, physicsClientId=w.cid)):
        lo = min(lo, float(p.getAABB(b.body, link, physicsClientId=w.cid)[0][2]))
    on_peg = _touching(w, b.body, hook.body, hook.parts.get("peg", -1))
    others = [w.table, w.robot.body] + [x.body for oid, x in w.objects.items() if oid not in (what, on)]
    free = not any(_touching(w, b.body, o) for o in others)
    return lo, bool(on_peg and free and lo > 0.005)
