"""cut: bring the held knife's blade over the fruit, blade plane through its centre
(across a banana), and saw down through it to the table, then lift.

Perturbed approach (the data engine's `data record --perturb P`, which sets
`world.demo_perturb`): the blade is first pushed off course, 2.5–5 cm beside the
fruit's centre across the blade plane and anywhere from 4 cm above the fruit's top
to 40 % of its height below it, then the demonstrator corrects (up and over the
centre) and cuts as usual. The push's time window goes to `demo_perturb["skip"]`:
the recorder stores it and `data build` keeps no clip that overlaps it, so the flow
model learns the correction from such states, never the push (DART-style).
"""
from __future__ import annotations

import numpy as np

from bridgeact.runtime.scripted.clearance import hand_hits
from bridgeact.runtime.scripted.core import (Move, ScriptContext, ScriptFailure, aabb, base_frame, carry, centre_xy,
                                             obstacle_boxes, reachable, require_held, trackable)
from bridgeact.runtime.shapes import link_frame
from bridgeact.spec import Step


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


SLIP_M = 0.002  # the blade re-measured over the fruit when it moved this much in the hand on the way


def _tcp_for(R_bl: np.ndarray, c: np.ndarray, edge_z: float, along: float, T_ee_bl: np.ndarray) -> np.ndarray:
    """The TCP that puts the blade (turned to R_bl) with its edge at `along` metres from its root over the
    fruit's centre c, at height edge_z."""
    G = np.eye(4)
    G[:3, :3] = R_bl
    G[:3, 3] = np.array([c[0], c[1], edge_z]) - R_bl[:, 0] * along
    return G @ np.linalg.inv(T_ee_bl)


def stroke_frame(sc: ScriptContext, fruit: str, Bl: np.ndarray, T_ee_bl: np.ndarray, c: np.ndarray, bl: float,
                 top: float, boxes: list) -> np.ndarray:
    """The blade's orientation for the stroke: across a banana (of the two, the nearer the blade's heading
    now), as it is held for round fruit — or, where the hand would run into a neighbour at the bottom of
    the stroke or the arm cannot turn there from where it is (`trackable`) or reach its bottom, the next
    of those turned 90°, -90°, 180° (where none is both clear and passes the checks, the first clear one)."""
    yaw_now = np.arctan2(Bl[1, 0], Bl[0, 0])
    fb = sc.world.objects[fruit]
    if fb.state.get("shape") == "banana":  # cut across: the blade runs perpendicular to the banana
        F = base_frame(sc, fruit)
        ax = np.arctan2(F[1, 0], F[0, 0]) + np.pi / 2
        yaws = sorted([ax, ax + np.pi], key=lambda a: abs((a - yaw_now + np.pi) % (2 * np.pi) - np.pi))
    else:
        yaws = [yaw_now + d for d in (0.0, np.pi / 2, -np.pi / 2, np.pi)]
    frames = [_rz(y - yaw_now) @ Bl[:3, :3] for y in yaws]
    clear = []
    for R in frames:
        low, high = (_tcp_for(R, c, z, 0.55 * bl, T_ee_bl) for z in (0.003, top + 0.05))
        if hand_hits(low[:3, 3], float(np.arctan2(low[1, 1], low[0, 1])), boxes):
            continue
        if not sc.emb.checks_reach or (trackable(sc, high) and reachable(sc, low)):
            return R
        clear.append(R)  # the IK pre-check misses some reachable poses: a clear one is still worth a try
    return (clear or frames)[0]


def script(sc: ScriptContext, step: Step, i: int):
    knife, fruit = step.tool, step.target
    require_held(sc, knife)
    kb, fb = sc.world.objects[knife], sc.world.objects[fruit]
    bl = kb.state["blade_length"]
    flo, fhi = aabb(sc, fruit)
    c = centre_xy(sc, fruit)
    # Lift the knife clear of the fruit first.
    T = sc.robot.commanded_tcp()
    Bl = link_frame(kb.body, kb.state["blade_link"], sc.cid)
    lift = max(fhi[2] + 0.06 - Bl[2, 3], 0.04)
    T[2, 3] += lift
    yield Move(T, speed=0.5)
    # Blade frame relative to the TCP (rigid grasp).
    Bl = link_frame(kb.body, kb.state["blade_link"], sc.cid)
    T_ee_bl = np.linalg.inv(sc.robot.tcp()) @ Bl
    top = fhi[2]
    R_bl = stroke_frame(sc, fruit, Bl, T_ee_bl, c, bl, top, obstacle_boxes(sc, (knife, fruit)))
    x_along = R_bl[:, 0]
    pivot = 0.55 * bl

    grip = {"T_ee_bl": T_ee_bl}  # the blade in the TCP frame: re-measured if the knife turned in the hand

    def tcp_for(edge_z: float, shift: float = 0.0) -> np.ndarray:
        return _tcp_for(R_bl, c, edge_z, pivot + shift, grip["T_ee_bl"])

    pert = getattr(sc.world, "demo_perturb", None)
    if pert is not None:
        rng = pert["rng"]
        G = tcp_for(top + rng.uniform(-0.4 * (fhi[2] - flo[2]), 0.04))
        G[:3, 3] += R_bl[:, 1] * rng.choice([-1.0, 1.0]) * rng.uniform(0.025, 0.05)  # across the blade plane
        t_push = sc.world.sim_time
        yield Move(G, speed=0.5)
        pert["skip"].append((t_push, sc.world.sim_time))
        yield Move(tcp_for(top + 0.03), speed=0.3)  # the correction: up and over the centre
    yield from carry(sc, tcp_for(top + 0.05), speed=0.5, held=knife)
    now = np.linalg.inv(sc.robot.tcp()) @ link_frame(kb.body, kb.state["blade_link"], sc.cid)
    if np.linalg.norm(now[:3, 3] - grip["T_ee_bl"][:3, 3]) > SLIP_M:
        grip["T_ee_bl"] = now
        sc.events.append("the knife moved in the hand on the way: its blade re-measured")
        yield Move(tcp_for(top + 0.05), speed=0.3)
    yield Move(tcp_for(top + 0.015), speed=0.3)
    table = 0.003
    zs = np.linspace(top + 0.015, table, 7)[1:]
    for k, z in enumerate(zs):
        yield Move(tcp_for(z, 0.012 if k % 2 == 0 else -0.012), speed=0.2, tol=0.01, timeout=2.0)
    yield Move(tcp_for(table, 0.0), speed=0.2, tol=0.02, timeout=1.5)
    T = sc.robot.commanded_tcp()
    T[2, 3] += 0.08
    yield Move(T, speed=0.4, tol=0.02)
    if not fb.state.get("cut"):
        raise ScriptFailure(f"`{fruit}` was not cut (blade passed {fb.state.get('depth', 0):.0%} of it)")
