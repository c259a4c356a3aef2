"""grasp: close the hand on the target, in the grasp style the next op needs.

Styles: `handle` (articulated furniture: across the handle bar, approach into the
door), `knife` (top-down across the handle), `side` (horizontal approach; for
pouring, perpendicular to the pour direction so the tilt is a wrist roll),
`rim_pour` (a container that is poured from but too wide for `side`, or where no flip
of the side grasp can be reached, tracked from its pregrasp and tilted over the target,
or a mug whose handle would be beside the fingers: top-down, pinching its wall on the
side away from the target, clear of a mug's handle), `rim` (pinch the wall: mug
opposite its handle, bowl, basket), `neck` (a bottle: top-down across its neck, which
the fingers always span), `top` (top-down across the body).

The fingers open fully, except across a handle bar and on the rim of a round container
so narrow that the inner finger would land on the far wall (`opening`). Of the grasp and
its 180° flip the one is taken whose straight move from the arm's pose to the pregrasp the
controller can track and (pouring) whose tilt over the target the arm reaches.
"""
from __future__ import annotations

import numpy as np

from bridgeact.runtime.scripted.clearance import first_clear_yaw
from bridgeact.runtime.scripted.core import (Gripper, Move, ScriptContext, ScriptFailure, aabb, base_frame, centre_xy,
                                   choose_flip, flip, frame, free_yaws, home_yaw, obstacle_boxes, offset, part,
                                   rotate_about, top_down, translated)
from bridgeact.runtime.scripted.pour_grasp import pour_tilt, rim_pour_grasp, side_works, tilt_ok
from bridgeact.spec import Step

ARTICULATED = ("oven", "cabinet", "drawer")


def _near_yaw(yaws: list[float], ref: float) -> float:
    """The yaw (mod 180°) closest to ref."""
    def d(a: float) -> float:
        x = (a - ref) % np.pi
        return min(x, np.pi - x)
    return min(yaws, key=d)


def style_for(sc: ScriptContext, i: int, step: Step) -> str:
    t = sc.world.objects[step.target].spec.type
    nxt = sc.next_use(i, step.target)
    if t in ARTICULATED:
        return "handle"
    if t == "knife":
        return "knife"
    if nxt is not None and nxt.op == "pour" and nxt.tool == step.target:
        wide = 2 * sc.world.objects[step.target].spec.size["radius"] > SIDE_MAX_WIDTH_M
        return "rim_pour" if wide and t in ("cup", "mug", "bowl") else "side"
    if t in ("mug", "bowl", "basket"):
        return "rim"
    if t == "bottle":
        return "neck"
    return "top"


HANDLE_OPEN_M = 0.05  # opening for straddling a handle bar (the back finger fits behind the bar)
SIDE_MAX_WIDTH_M = 0.072  # a side grasp closes across the whole body: the fingers open 8 cm


def handle_grasp(sc: ScriptContext, oid: str) -> np.ndarray:
    """Horizontal bars (oven, drawer): from above, fingers straddling the bar front and back
    (rigid in the door frame, so the palm never meets the door). Vertical bars (cabinet):
    from the front, across the bar, the approach pitched down by the embodiment's
    `handle_pitch_deg` (the Franka's wrist cannot point level this low)."""
    b = sc.world.objects[oid]
    H = part(sc, oid, "handle")
    inward = H[:3, 0]  # handle frame +x points into the door/drawer front
    if b.state.get("bar_axis", "y") == "y":
        return frame(H[:3, 3] + H[:3, 2] * 0.004, -H[:3, 2], inward)
    T = frame(H[:3, 3], inward, H[:3, 1])
    side = np.cross([0.0, 0.0, 1.0], inward)
    if np.linalg.norm(side) > 0.3 and sc.emb.handle_pitch_deg:
        T = rotate_about(T, side, np.radians(sc.emb.handle_pitch_deg), H[:3, 3])
    return T


FINGER_THICK_M = 0.01  # a finger's thickness along the closing axis


def opening(sc: ScriptContext, oid: str, style: str) -> float:
    """How far the fingers open before closing: across a handle bar, or fully — except on the rim of a
    round container so narrow that the inner finger, fully open, would land on the far wall: then the
    wall plus 1.5 cm each side."""
    if style == "handle":
        return HANDLE_OPEN_M
    s = sc.world.objects[oid].spec
    w = sc.emb.max_width_m
    if style in ("rim", "rim_pour") and "radius" in s.size:
        R, wall = s.size["radius"], s.size["wall"]
        past_centre = w / 2 - (R - wall / 2) + FINGER_THICK_M  # the inner finger's far face, beyond the centre
        if past_centre > R - wall - 0.004:
            return wall + 0.03
    return w


def grasp_pose(sc: ScriptContext, i: int, step: Step, style: str) -> np.ndarray:
    w, oid = sc.world, step.target
    b = w.objects[oid]
    s = b.spec
    lo, hi = aabb(sc, oid)
    c = centre_xy(sc, oid)
    h = hi[2] - lo[2]
    if style == "handle":
        return handle_grasp(sc, oid)
    if style == "knife":
        B = base_frame(sc, oid)  # handle bottom centre, x along the knife
        pos = B[:3, 3] + B[:3, 2] * (0.55 * b.state["blade_height"])
        return top_down(pos, np.arctan2(B[1, 1], B[0, 1]))
    if style == "side":
        nxt = sc.next_use(i, oid)
        if nxt is not None and nxt.op == "pour":
            d = centre_xy(sc, nxt.target) - c
            d = d / np.linalg.norm(d)
            a = np.array([-d[1], d[0]])  # z × d: the tilt axis
            z = a if a @ c > 0 else -a
            if s.type == "mug":  # come from the side away from the handle
                z = a if a @ handle_dir(sc, oid) > 0 else -a
            pos = np.array([c[0], c[1], lo[2] + 0.55 * h])
            return frame(pos, (*z, 0.0), (*d, 0.0))
        z = c / np.linalg.norm(c)
        pos = np.array([c[0], c[1], lo[2] + min(0.45 * h, 0.09)])
        return frame(pos, (*z, 0.0), (-z[1], z[0], 0.0))
    if style == "rim_pour":
        return rim_pour_grasp(sc, i, oid)
    if style == "neck":
        return top_down(np.array([c[0], c[1], lo[2] + b.height - 0.015]), home_yaw())  # the neck is its own link
    if style == "rim":
        B = base_frame(sc, oid)
        if s.type == "mug":
            hd = B[:3, :3] @ np.asarray(b.state["handle_dir_local"], float)
            u = -hd[:2] / np.linalg.norm(hd[:2])
            r = s.size["radius"] - s.size["wall"] / 2
        elif s.type == "basket":
            toward = -c / np.linalg.norm(c)
            axes = [B[:2, 0], -B[:2, 0], B[:2, 1], -B[:2, 1]]
            k = int(np.argmax([a @ toward for a in axes]))
            u = axes[k]
            r = (s.size["x"] if k < 2 else s.size["y"]) / 2 - s.size["wall"] / 2
        else:
            u = -c / np.linalg.norm(c)
            r = s.size["radius"] - s.size["wall"] / 2
        pos = np.array([c[0] + u[0] * r, c[1] + u[1] * r, hi[2] - 0.014])
        return top_down(pos, np.arctan2(u[1], u[0]))
    # top: of the closing yaws the shape allows, the first whose hand is clear of the neighbours
    if s.type == "block":
        B = base_frame(sc, oid)
        yaw = np.arctan2(B[1, 0], B[0, 0])
        psi = _near_yaw([yaw, yaw + np.pi / 2], home_yaw())
        yaws, z = [psi, psi + np.pi / 2], lo[2] + max(0.5 * h, min(h - 0.02, 0.03))
    elif s.type == "fruit" and b.state.get("shape") == "banana":
        B = base_frame(sc, oid)
        yaws, z = [np.arctan2(B[1, 0], B[0, 0]) + np.pi / 2], lo[2] + 0.5 * h
    elif s.type == "fruit":
        yaws, z = free_yaws(), lo[2] + 0.5 * h
    else:
        yaws, z = free_yaws(), lo[2] + max(0.5 * h, h - 0.025)
    pos = np.array([c[0], c[1], z])
    return top_down(pos, first_clear_yaw(pos, yaws, obstacle_boxes(sc, oid), sc.emb.max_width_m))


def script(sc: ScriptContext, step: Step, i: int):
    oid = step.target
    style = style_for(sc, i, step)
    T = grasp_pose(sc, i, step, style)
    if style == "side" and sc.emb.checks_reach and not any(side_works(sc, i, oid, X) for X in (T, flip(T))):
        style = "rim_pour"  # the arm cannot turn its wrist level there, or pour from it: pinch the rim instead
        T = grasp_pose(sc, i, step, style)
    T = choose_flip(sc, T, also=pour_tilt(sc, i, oid, T), path_to=lambda X: offset(X, 0.10))
    if style in ("side", "rim_pour") and sc.emb.checks_reach and not tilt_ok(sc, i, oid, T) \
            and tilt_ok(sc, i, oid, flip(T)):
        T = flip(T)  # the other flip can follow the pour's tilt
    yield Gripper(opening(sc, oid, style), 0.3)
    pre = offset(T, 0.10)
    # Come down onto the pregrasp from above everything on the table (open doors, drawers).
    top = min(0.5, max(sc.world.object_aabb(o)[1][2] for o in sc.world.objects) + 0.05)
    here = sc.robot.commanded_tcp()
    if here[2, 3] < top - 0.02 and np.linalg.norm(here[:2, 3] - pre[:2, 3]) > 0.05:
        yield Move(translated(here, (0, 0, top - here[2, 3])), speed=1.0, tol=0.02)
    if pre[2, 3] < top - 0.02:
        via = pre.copy()
        via[2, 3] = top
        yield Move(via, speed=1.0, blend=0.02)
    yield Move(pre, speed=1.0)
    yield Move(offset(T, 0.03), speed=0.6, blend=0.01)
    yield Move(T, speed=0.25, tol=0.004, timeout=4.0)
    yield Gripper(0.0, 0.7)
    width = sc.robot.gripper_width()
    if width < 0.002:
        raise ScriptFailure(f"grasp of `{oid}` closed on nothing (finger gap {width * 1000:.1f} mm)")
    if not sc.world.in_gripper(oid):
        raise ScriptFailure(f"grasp of `{oid}`: the fingers do not both touch it")
    sc.held, sc.grasp_style = oid, style
    sc.T_ee_obj = np.linalg.inv(sc.robot.tcp()) @ base_frame(sc, oid)
