"""The reachability check: can the arm do every step of a generated scene?

`OPS[op](objects, state, step, next_step)` gives a step's key poses (runtime/generate/poses.py has
the grasps and the shared rules) — alternatives of T_world_ee lists, or a reason the step cannot be
done — and updates the symbolic `State` for the next step. `unreachable(scenes)` solves the key poses
of many scenes in one IK batch (runtime/generate/kinematics.py) and says, per scene, which step
the arm cannot do (None: it can do them all).
"""
from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

from bridgeact.geometry.hang import turn_to_peg
from bridgeact.runtime.generate import geometry as G
from bridgeact.runtime.generate import kinematics
from bridgeact.runtime.generate.poses import (
    FREE_YAWS, HOME_YAW, POUR_ANGLE, PULL_TO, TIP, State, approach, arc, flip, grasp_pose, grasp_style, handle_grasp,
    interp, offset, top_down, translated,
)
from bridgeact.runtime.scripted.clearance import first_clear_yaw, hand_hits
from bridgeact.runtime.scripted.hang_on import gap_xy
from bridgeact.skills.poses import rotated_about
from bridgeact.spec import ObjectSpec, footprint_radius
from bridgeact.spec.ops import affordance_params

TRACK_POINTS = 5  # a tracked motion (the pour's tilt) is checked at this many poses along it


class Track(list):
    """Poses along one continuous motion, in order: the arm must follow them without changing its
    joint branch (kinematics.solve_paths), not only reach each."""


Alternatives = list[list]  # per alternative: poses (4, 4) and Tracks
OpPoses = Callable[[dict[str, ObjectSpec], State, dict, "dict | None"], "Alternatives | str"]
INTO = ("bowl", "basket", "drawer")


FINGER_R, PALM_R, PALM_BACK = 0.03, 0.05, 0.06  # the hand as spheres: fingers at the TCP, the palm behind it


def blocked(objs: dict[str, ObjectSpec], st: State, T: np.ndarray, ignore: str, back: float = 0.10) -> str | None:
    """The first object the hand would run into at a top-down grasp T (clearance.py's hand against the
    other objects' boxes), or on the straight approach from `back` metres behind T to T (fingers and palm
    as spheres against each object's footprint cylinder), or None."""
    z_axis = T[:3, 2]
    if z_axis[2] < -0.9 and hand_hits(T[:3, 3], math.atan2(T[1, 1], T[0, 1]), boxes(objs, st, ignore), 0.08):
        return f"the hand at the grasp of `{ignore}` would run into a neighbour"
    for k in range(6):
        tcp = T[:3, 3] - z_axis * back * k / 5
        for centre, r in ((tcp, FINGER_R), (tcp - z_axis * PALM_BACK, PALM_R)):
            for o in objs.values():
                if o.id == ignore or o.type in G.FURNITURE_TYPES + ("hook",):
                    continue
                gap = float(np.linalg.norm(centre[:2] - _xy(o, st))) - footprint_radius(o.type, o.size)
                if gap < r and centre[2] - r < G.height(o) + 0.005:
                    return f"the hand would run into `{o.id}` on its way to `{ignore}`"
    return None


def _grasp(objs: dict[str, ObjectSpec], st: State, oid: str, step: dict, toward=None) -> list[np.ndarray] | str:
    """[the grasp, its flip] for the object a step holds (as runtime/scripted/grasp.py would take it),
    or why there is none (too wide, or the hand's approach runs into a neighbour)."""
    T = grasp_pose(objs[oid], st, grasp_style(objs[oid], step), toward, boxes(objs, st, oid))
    if isinstance(T, str):
        return T
    return blocked(objs, st, T, oid) or [T, flip(T)]


def boxes(objs: dict[str, ObjectSpec], st: State, ignore: str | tuple[str, ...]) -> list:
    """The other objects as clearance.py's obstacle boxes, where they stand now."""
    ignore = (ignore,) if isinstance(ignore, str) else ignore
    return [G.box(o, tuple(_xy(o, st))) for o in objs.values() if o.id not in ignore]


def _xy(o: ObjectSpec, st: State) -> np.ndarray:
    return np.asarray(st.xy.get(o.id, o.position[:2]), float)


def _fraction(o: ObjectSpec, st: State) -> float:
    return st.joint.get(o.id, (o.joint or {}).get("start", 0.0))


def open_(objs, st, step, nxt):
    o = objs[step["target"]]
    f0, goal = _fraction(o, st), min(1.0, float(affordance_params("open", step.get("params"))["fraction"]) + 0.03)
    st.joint[o.id] = goal
    T0 = handle_grasp(o, f0)
    if o.type == "oven" and goal > PULL_TO:
        hd = G.oven_door_height(o)

        def tcp_at(f: float, press: float = 0.0) -> np.ndarray:
            c = G.moving_frame(o, f) @ np.array([0.016 - press, 0.0, hd - 0.03, 1.0])
            return top_down(c[:3] + np.array([0, 0, TIP]), HOME_YAW)

        down = [translated(tcp_at(PULL_TO), (0, 0, 0.08)), tcp_at(PULL_TO), tcp_at((PULL_TO + goal) / 2, 0.008),
                tcp_at(goal, 0.008)]
        return [approach(T) + arc(o, T, f0, PULL_TO) + down for T in (T0, flip(T0))]
    return [approach(T) + arc(o, T, f0, goal) for T in (T0, flip(T0))]


def close(objs, st, step, nxt):
    o = objs[step["target"]]
    f0 = _fraction(o, st)
    goal = max(0.0, float(affordance_params("close", step.get("params"))["fraction"]) - 0.05)
    st.joint[o.id] = goal
    T0 = handle_grasp(o, f0)
    return [approach(T) + arc(o, T, f0, goal) for T in (T0, flip(T0))]


def pickup(objs, st, step, nxt):
    g = _grasp(objs, st, step["target"], step)
    if isinstance(g, str):
        return g
    h = float(affordance_params("pickup", step.get("params"))["height_m"])
    st.held = step["target"]
    return [approach(T) + [translated(T, (0, 0, h))] for T in g]


def pull(objs, st, step, nxt):
    o = objs[step["target"]]
    dist = float(affordance_params("pull", step.get("params"))["distance_m"])
    if o.type == "drawer":
        f0 = _fraction(o, st)
        goal = min(1.0, f0 + (dist + 0.01) / G.drawer_travel(o))
        st.joint[o.id] = goal
        T0 = handle_grasp(o, f0)
        return [approach(T) + arc(o, T, f0, goal) for T in (T0, flip(T0))]
    g = _grasp(objs, st, o.id, step)
    if isinstance(g, str):
        return g
    st.xy[o.id] = tuple(_xy(o, st) + np.array([-dist, 0.0]))
    return [approach(T) + [translated(T, (-(dist + 0.01), 0, 0.004)), translated(T, (-(dist + 0.01), 0, 0.1))] for T in g]


def _extent(o: ObjectSpec, d: np.ndarray) -> float:
    """How far the object's box reaches from its centre along the unit xy direction d."""
    yaw = math.radians(o.yaw_deg)
    if o.type in ("block", "basket"):
        hx, hy = o.size["x"] / 2, o.size["y"] / 2
        ax = abs(hx * math.cos(yaw)) + abs(hy * math.sin(yaw))
        ay = abs(hx * math.sin(yaw)) + abs(hy * math.cos(yaw))
        return ax * abs(d[0]) + ay * abs(d[1])
    if o.type == "fruit" and o.shape == "banana":
        return 2.2 * o.size["radius"]
    r = o.size["radius"] + (o.size.get("handle", 0.0) if o.type == "mug" else 0.0)
    return r


def push(objs, st, step, nxt):
    from bridgeact.runtime.predicates import _dir_vector

    o = objs[step["target"]]
    prm = affordance_params("push", step.get("params"))
    dist = float(prm["distance_m"])
    d = _dir_vector(prm["direction"])[:2]
    c = _xy(o, st)
    z = min(0.4 * G.height(o), 0.02) + TIP
    start = np.array([*(c - d * (_extent(o, d) + 0.03)), z])
    st.xy[o.id] = tuple(c + d * dist)
    T0 = top_down(start, math.atan2(d[1], d[0]) + math.pi / 2)
    out = []
    for T in (T0, flip(T0)):
        end = translated(T, (*(d * (dist + 0.035)), 0.0))
        out.append([translated(T, (0, 0, 0.08)), T, end, translated(end, (*(-d * 0.02), 0.08))])
    return out


def _target_top_and_floor(t: ObjectSpec, st: State) -> tuple[np.ndarray, float, float, float]:
    """A place/pour target's (centre xy, top z, floor z, usable inner radius)."""
    if t.type == "drawer":
        c, _, half_w, floor = G.drawer_tray(t, _fraction(t, st))
        return c[:2], t.size["z"], floor, half_w
    inner = {"bowl": lambda s: s["radius"] - s["wall"], "basket": lambda s: min(s["x"], s["y"]) / 2 - s["wall"],
             "plate": lambda s: s["radius"]}.get(t.type, lambda s: s.get("radius", 0.03))
    return _xy(t, st), G.height(t), 0.008 if t.type in ("bowl", "basket") else 0.0, inner(t.size)


def place(objs, st, step, nxt):
    tool, tgt = objs[step["tool"]], objs[step["target"]]
    g = _grasp(objs, st, tool.id, step)
    if isinstance(g, str):
        return g
    c_t, top, floor, _ = _target_top_and_floor(tgt, st)
    c = _xy(tool, st)
    lift = max(top + 0.06, 0.03)
    goal = floor + 0.02 if tgt.type in INTO else top + 0.006
    st.xy[tool.id], st.held = tuple(c_t), None
    out = []
    for T in g:
        over = translated(T, (*(c_t - c), lift))
        low = translated(T, (*(c_t - c), goal))
        out.append(approach(T) + [translated(T, (0, 0, lift)), over, low, offset(low, 0.10)])
    return out


def pour(objs, st, step, nxt):
    """The side grasp's poses and, as the demonstrator falls back to it where it cannot turn its wrist
    level, the rim grasp's."""
    tool, tgt = objs[step["tool"]], objs[step["target"]]
    c_t, top, _, r_in = _target_top_and_floor(tgt, st)
    c = _xy(tool, st)
    style = grasp_style(tool, step)
    grasps, why = [], ""
    for s in [style] + (["rim_pour"] if style == "side" else []):
        T = grasp_pose(tool, st, s, c_t)
        why = T if isinstance(T, str) else blocked(objs, st, T, tool.id)
        if not why:
            grasps += [T, flip(T)]
    if not grasps:
        return why
    h, R = G.height(tool), tool.size["radius"]
    d = (c_t - c) / max(np.linalg.norm(c_t - c), 1e-6)
    lift = max(top + 0.02, 0.03)
    lip = np.array([*(c + d * R), h + lift])
    goal = np.array([*(c_t - d * 0.3 * max(r_in, 0.03)), top + h + 0.012])
    axis = np.array([-d[1], d[0], 0.0])
    st.held = tool.id
    out = []
    for T in grasps:
        over = translated(translated(T, (0, 0, lift)), goal - lip)
        tilt = Track(rotated_about(over, axis, POUR_ANGLE * k / (TRACK_POINTS - 1), goal) for k in range(TRACK_POINTS))
        out.append(approach(T) + [translated(T, (0, 0, lift)), tilt])
    return out


def press(objs, st, step, nxt):
    o = objs[step["target"]]
    top = np.array([*_xy(o, st), o.size["height"]])
    z_down = top[2] + TIP - 0.013
    obstacles = boxes(objs, st, o.id)
    yaw = first_clear_yaw(np.array([top[0], top[1], z_down]), FREE_YAWS, obstacles)
    if hand_hits(np.array([top[0], top[1], z_down]), yaw, obstacles):
        return "the hand would run into a neighbour at every yaw"
    T0 = top_down(top + np.array([0, 0, 0.06 + TIP]), yaw)
    out = []
    for T in (T0, flip(T0)):
        down = T.copy()
        down[2, 3] = z_down
        out.append([T, down])
    return out


def _rz(a: float) -> np.ndarray:
    return G.rz(a)[:3, :3]


RING_ROOM_M = 0.004  # threaded, the peg must stay this far from the mug's body (a short handle leaves less)


def hang_on(objs, st, step, nxt):
    mug, hook = objs[step["tool"]], objs[step["target"]]
    hole_x = (0.002 + mug.size["handle"] - 2 * 0.004) / 2  # the hole's centre out from the handle's root
    room = hole_x - 0.002 - G.PEG_TOP
    if room < RING_ROOM_M:
        return f"the mug's handle leaves the peg {room * 1000:.1f} mm from its body"
    g = _grasp(objs, st, mug.id, step)
    if isinstance(g, str):
        return g
    root, e, L = G.peg(hook)
    tip = root + e * L
    hole, radial, hole_half = G.mug_hole(mug, tuple(_xy(mug, st)))
    lift = max(root[2] + 0.06 - hole[2], 0.03)
    turn = turn_to_peg(radial, e)
    z_in = root[2] + G.PEG_THREAD_Z
    beyond = tip + e * 0.04
    on = tip - e * min(0.04, 0.4 * L)
    rest = np.array([on[0], on[1], root[2] + G.PEG_TOP - hole_half - 0.003])
    contact = np.array([on[0], on[1], root[2] + G.PEG_TOP])
    com0 = np.array([*_xy(mug, st), 0.3 * mug.size["height"]])
    path = (np.r_[_xy(mug, st), 0.0], beyond)
    reach = footprint_radius(mug.type, mug.size) + 0.03
    crosses = min(gap_xy(*path, np.r_[_xy(hook, st), 0.0], np.r_[_xy(hook, st), 0.0]),
                  gap_xy(*path, root, tip)) <= reach
    over = hook.size["height"] + 0.03 + hole[2]  # the hole's height with the mug's bottom over the hook
    st.held = None
    out = []
    for T in g:
        R = _rz(turn) @ T[:3, :3]
        v = T[:3, :3].T @ (hole - T[:3, 3])  # the hole in the TCP frame

        def tcp_for(goal: np.ndarray) -> np.ndarray:
            M = np.eye(4)
            M[:3, :3] = R
            M[:3, 3] = goal - R @ v
            return M

        com = rest + _rz(turn) @ (com0 - hole)
        w = com - contact
        w -= (w @ e) * e
        ang = math.atan2(float(np.cross(w, [0, 0, -1.0]) @ e), float(w @ np.array([0, 0, -1.0])))
        T_rest = tcp_for(rest)
        swing = [rotated_about(T_rest, e, ang * k / 2, contact) for k in (1, 2)]
        up = translated(T, (0, 0, over - hole[2])) if crosses else translated(T, (0, 0, lift))
        to = tcp_for(np.r_[beyond[:2], over]) if crosses else tcp_for(np.r_[beyond[:2], z_in + 0.05])
        out.append(approach(T) + [translated(T, (0, 0, lift)), Track(interp(up, to, TRACK_POINTS)),
                                  tcp_for(np.r_[beyond[:2], z_in + 0.05]),
                                  tcp_for(np.r_[beyond[:2], z_in]), tcp_for(np.r_[on[:2], z_in]), T_rest] + swing)
    return out


def cut(objs, st, step, nxt):
    knife, fruit = objs[step["tool"]], objs[step["target"]]
    g = _grasp(objs, st, knife.id, step)
    if isinstance(g, str):
        return g
    _, Bl, bl = G.knife_frames(knife)
    c = _xy(fruit, st)
    top = G.height(fruit)
    lift = max(top + 0.06 - Bl[2, 3], 0.04)
    yaw_now = math.atan2(Bl[1, 0], Bl[0, 0])
    if fruit.shape == "banana":  # runtime/scripted/cut.stroke_frame's candidates, in its order
        ax = math.radians(fruit.yaw_deg) + math.pi / 2
        yaws = sorted((ax, ax + math.pi), key=lambda a: abs((a - yaw_now + math.pi) % (2 * math.pi) - math.pi))
    else:
        yaws = [yaw_now + d for d in (0.0, math.pi / 2, -math.pi / 2, math.pi)]
    obstacles = boxes(objs, st, (knife.id, fruit.id))
    st.held = knife.id
    out = []
    for T in g:
        T_ee_bl = np.linalg.inv(T) @ Bl

        def tcp_for(R_bl: np.ndarray, edge_z: float, shift: float = 0.0) -> np.ndarray:
            M = np.eye(4)
            M[:3, :3] = R_bl
            M[:3, 3] = np.array([c[0], c[1], edge_z]) - R_bl[:, 0] * (0.55 * bl + shift)
            return M @ np.linalg.inv(T_ee_bl)

        for y in yaws:  # every orientation the hand is clear at (the demonstrator takes a reachable one)
            R_bl = _rz(y - yaw_now) @ Bl[:3, :3]
            low = tcp_for(R_bl, 0.003)
            if hand_hits(low[:3, 3], math.atan2(low[1, 1], low[0, 1]), obstacles):
                continue
            turn = Track(interp(translated(T, (0, 0, lift)), tcp_for(R_bl, top + 0.05), TRACK_POINTS))
            out.append(approach(T) + [turn, tcp_for(R_bl, top + 0.015), tcp_for(R_bl, 0.003, 0.012),
                                      tcp_for(R_bl, 0.003, -0.012)])
    return out or "the hand would run into a neighbour at every blade heading"


OPS: dict[str, OpPoses] = {"open": open_, "close": close, "pickup": pickup, "pull": pull, "push": push,
                           "place": place, "pour": pour, "press": press, "hang_on": hang_on, "cut": cut}


def scene_poses(objects: Sequence[ObjectSpec], steps: Sequence[dict]) -> list[Alternatives] | str:
    """Every step's alternatives, in order, or the first reason a step cannot be done."""
    objs = {o.id: o for o in objects}
    st = State()
    out = []
    for i, s in enumerate(steps):
        alts = OPS[s["op"]](objs, st, s, steps[i + 1] if i + 1 < len(steps) else None)
        if isinstance(alts, str):
            return f"step {i} ({s['op']}): {alts}"
        out.append(alts)
    return out


def _check(alts: list[list]) -> list[bool]:
    """Whether each alternative's poses are all reachable and its tracks all trackable (one batch each)."""
    poses = [T for alt in alts for T in alt if not isinstance(T, Track)]
    tracks = [list(T) for alt in alts for T in alt if isinstance(T, Track)]
    ok = kinematics.solve(np.array(poses)) if poses else np.zeros(0, bool)
    ok_t = kinematics.solve_paths(np.array(tracks)) if tracks else np.zeros(0, bool)
    out, k, kt = [], 0, 0
    for alt in alts:
        n = sum(not isinstance(T, Track) for T in alt)
        m = len(alt) - n
        out.append(bool(ok[k:k + n].all() and ok_t[kt:kt + m].all()))
        k, kt = k + n, kt + m
    return out


def unreachable(scenes: Sequence[tuple[Sequence[ObjectSpec], Sequence[dict]]]) -> list[str | None]:
    """Per scene (objects, steps): None when the arm reaches every step's key poses (with one of the
    step's alternatives), else which step it cannot do. The first alternatives of all steps are
    solved in one batch, the others only for the steps whose earlier ones failed."""
    per_scene = [scene_poses(objs, steps) for objs, steps in scenes]
    why: list[str | None] = [sp if isinstance(sp, str) else None for sp in per_scene]
    open_steps = [(n, i) for n, sp in enumerate(per_scene) if not isinstance(sp, str) for i in range(len(sp))]
    n_alts = max((len(alts) for sp in per_scene if not isinstance(sp, str) for alts in sp), default=0)
    failed = []  # steps whose every alternative failed
    for a in range(n_alts):
        failed += [(n, i) for n, i in open_steps if a >= len(per_scene[n][i])]
        todo = [(n, i) for n, i in open_steps if why[n] is None and a < len(per_scene[n][i])]
        good = _check([per_scene[n][i][a] for n, i in todo])
        open_steps = [ni for ni, g in zip(todo, good) if not g]
    for n, i in failed + open_steps:
        if why[n] is None:
            why[n] = f"step {i} ({scenes[n][1][i]['op']}): a key pose is out of the arm's reach"
    return why
