"""hang_on: thread the held mug's handle ring over the hook's peg and let it hang.

The mug is turned about the vertical so the ring's hole axis lies along the peg,
brought past the peg's tip (above the stopper; over the hook's top first when the
straight way there runs through the hook), slid toward the post, lowered
until the ring's top bar rests on the peg, then swung about the peg into its
hanging pose (so it does not swing when let go), released, and the hand backs off.

Perturbed approach (the data engine's `data record --perturb P`, which sets
`world.demo_perturb`): before the approach the mug is first pushed off course —
either near the point beyond the peg's tip with its handle turned 15–45° wrong (or
not turned at all), or low beside the peg at its tip (the ring missed the peg) —
and the demonstrator corrects from there. The push's time window goes to
`demo_perturb["skip"]`, so `data build` keeps the correction and not the push.
"""
from __future__ import annotations

from typing import Callable, Iterator

import numpy as np

from bridgeact.runtime.props_state import handle_turn_to_peg, peg_axis, ring_rest
from bridgeact.runtime.scripted.core import (Gripper, Move, ScriptContext, ScriptFailure, Wait, aabb, base_frame, carry,
                                   centre_xy, offset, part, require_held, rotate_about, translated)
from bridgeact.spec import Step, footprint_radius


SLIP_M = 0.002  # past the peg's tip, the ring re-measured when it is this far from where it was brought


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    R = np.eye(4)
    R[:2, :2] = [[c, -s], [s, c]]
    return R


def script(sc: ScriptContext, step: Step, i: int):
    mug, hook = step.tool, step.target
    require_held(sc, mug)
    mb, hb = sc.world.objects[mug], sc.world.objects[hook]
    axis = peg_axis(sc.world, hook)
    P, e, L, tip = axis  # e: from the post toward the tip
    peg_top = hb.state["peg_half"]
    # Lift well above the peg.
    lo, _ = aabb(sc, mug)
    Hh = part(sc, mug, "handle")
    hole = (Hh @ np.array([*mb.state["hole_local"], 1.0]))[:3]
    lift = max(P[2, 3] + 0.06 - hole[2], 0.03)
    yield Move(translated(sc.robot.commanded_tcp(), (0, 0, lift)), speed=0.5)
    # Turn so the handle points across the peg (hole axis along the peg).
    Hh = part(sc, mug, "handle")
    turn = handle_turn_to_peg(sc.world, mug, hook)
    T_now = sc.robot.commanded_tcp()
    hole = (Hh @ np.array([*mb.state["hole_local"], 1.0]))[:3]
    grip = {"T_ee_hole": np.linalg.inv(sc.robot.tcp()) @ np.r_[hole, 1.0]}  # the hole in the TCP frame

    def tcp_for(hole_goal: np.ndarray, yaw_err: float = 0.0) -> np.ndarray:
        T = T_now.copy()
        T[:3, :3] = _rz(turn + yaw_err)[:3, :3] @ T_now[:3, :3]
        T[:3, 3] = hole_goal - T[:3, :3] @ grip["T_ee_hole"][:3]
        return T

    # Threading height: the ring's top bar clears the tip stopper, its bottom bar the peg.
    z_in = P[2, 3] + (hb.state["stopper_h"] - peg_top) / 2
    beyond = tip + e * 0.04
    pert = getattr(sc.world, "demo_perturb", None)
    if pert is not None:
        yield from _push_off_course(sc, pert, tcp_for, tip, beyond, e, z_in, turn)
    over = over_the_hook(sc, mug, hook, beyond)
    if over is not None:  # the straight way past the tip runs through the hook: go over its top
        yield Move(translated(T_now, (0, 0, over - hole[2])), speed=0.5)
        yield Move(tcp_for(np.array([beyond[0], beyond[1], over])), speed=0.6)
    yield from carry(sc, tcp_for(np.array([beyond[0], beyond[1], z_in + 0.05])), speed=0.6)
    yield Move(tcp_for(np.array([beyond[0], beyond[1], z_in])), speed=0.4)
    hole_now = (part(sc, mug, "handle") @ np.array([*mb.state["hole_local"], 1.0]))[:3]
    if np.linalg.norm(hole_now - np.array([beyond[0], beyond[1], z_in])) > SLIP_M:  # the mug moved in the hand
        grip["T_ee_hole"] = np.linalg.inv(sc.robot.tcp()) @ np.r_[hole_now, 1.0]
        sc.events.append("the mug moved in the hand on the way: its ring re-measured")
        yield Move(tcp_for(np.array([beyond[0], beyond[1], z_in])), speed=0.3)
    on = ring_rest(sc.world, mug, hook, axis)  # the hole's top bar presses on the peg
    yield Move(tcp_for(np.array([on[0], on[1], z_in])), speed=0.15, tol=0.008, timeout=5.0)
    yield Move(tcp_for(on), speed=0.1, tol=1.0, timeout=3.0)
    require_held(sc, mug)
    # Swing about the peg into the hanging pose: centre of mass straight below the contact.
    import pybullet as pb

    com = np.asarray(pb.getBasePositionAndOrientation(mb.body, physicsClientId=sc.cid)[0])
    contact = np.array([on[0], on[1], P[2, 3] + peg_top])
    v = com - contact
    v -= (v @ e) * e
    ang = np.arctan2(np.cross(v, [0, 0, -1.0]) @ e, v @ np.array([0, 0, -1.0]))
    T0 = sc.robot.commanded_tcp()
    n = max(1, int(abs(ang) / np.radians(8)))
    for j in range(1, n + 1):
        yield Move(rotate_about(T0, e, ang * j / n, contact), speed=0.25, blend=None if j == n else 0.01,
                   tol=0.02, timeout=3.0)
    yield Gripper(sc.emb.max_width_m, 0.5)
    sc.held = None
    yield Move(offset(sc.robot.commanded_tcp(), 0.08), speed=0.4, tol=0.03, check=False)
    yield Wait(0.5)
    if sc.world.contacts(mug, hb.body, hb.parts["peg"]) == 0:
        raise ScriptFailure(f"`{mug}` is not on the peg of `{hook}`")


def gap_xy(a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, b1: np.ndarray, n: int = 24) -> float:
    """The least distance (m) between two xy segments (sampled)."""
    t = np.linspace(0.0, 1.0, n)[:, None]
    pa, pb = a0[:2] + t * (a1[:2] - a0[:2]), b0[:2] + t * (b1[:2] - b0[:2])
    return float(np.min(np.linalg.norm(pa[:, None] - pb[None], axis=2)))


def over_the_hook(sc: ScriptContext, mug: str, hook: str, beyond: np.ndarray) -> float | None:
    """The hole's height that carries the mug's bottom 3 cm over the hook's top, when the straight way
    from the mug to past the peg's tip passes within the mug's reach of the post or the peg; else None."""
    mb, hb = sc.world.objects[mug], sc.world.objects[hook]
    P, e, L, tip = peg_axis(sc.world, hook)
    post = base_frame(sc, hook)[:3, 3]
    c = centre_xy(sc, mug)
    reach = footprint_radius(mb.spec.type, mb.spec.size) + 0.03
    path = (np.r_[c, 0.0], beyond)
    if min(gap_xy(*path, post, post), gap_xy(*path, P[:3, 3], tip)) > reach:
        return None
    lo, _ = aabb(sc, mug)
    hole = (part(sc, mug, "handle") @ np.array([*mb.state["hole_local"], 1.0]))[:3]
    return float(aabb(sc, hook)[1][2] + 0.03 + hole[2] - lo[2])


def _push_off_course(sc: ScriptContext, pert: dict, tcp_for: Callable[[np.ndarray, float], np.ndarray],
                     tip: np.ndarray, beyond: np.ndarray, e: np.ndarray, z_in: float, turn: float) -> Iterator[Move]:
    """The perturbed approach (module note): the push, its window recorded in pert["skip"]."""
    rng = pert["rng"]
    across = np.cross([0.0, 0.0, 1.0], e)
    side = float(rng.choice([-1.0, 1.0]))
    t_push = sc.world.sim_time
    if rng.random() < 0.5:  # near the point beyond the tip, the handle turned wrong or not at all
        goal = beyond + across * side * rng.uniform(0.015, 0.04) + e * rng.uniform(-0.02, 0.02)
        goal[2] = z_in + rng.uniform(-0.02, 0.06)
        yaw_err = -turn if rng.random() < 0.4 else float(rng.choice([-1.0, 1.0]) * np.radians(rng.uniform(15, 45)))
        yield Move(tcp_for(goal, yaw_err), speed=0.6, tol=0.01, timeout=4.0)
    else:  # low beside the peg at its tip: the ring missed it
        goal = tip - e * rng.uniform(-0.02, 0.04) + across * side * rng.uniform(0.015, 0.03)
        yaw_err = float(np.radians(rng.uniform(-20, 20)))
        yield Move(tcp_for(np.array([goal[0], goal[1], z_in + 0.06]), yaw_err), speed=0.6, tol=0.01, timeout=4.0)
        goal[2] = z_in - rng.uniform(0.01, 0.04)
        yield Move(tcp_for(goal, yaw_err), speed=0.4, tol=0.01, timeout=3.0)
    pert["skip"].append((t_push, sc.world.sim_time))
