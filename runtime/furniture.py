"""Fixed catalogue objects: oven, cabinet, drawer (articulated), button, hook.

Local frame of every type: origin at the bottom centre of the footprint, +z up,
the front (door, drawer, handle, peg) facing −x, i.e. toward the robot at
yaw 0. Parts are links of one multi-body so they segment as `<id>/<part>`:

- oven: body (−1), door (0, revolute about y at the bottom front edge), handle (1)
- cabinet: body, door (revolute about z at the robot's right edge), handle
- drawer: body, drawer (prismatic along −x), handle
- button: body (housing), cap (prismatic along z, spring-loaded)
- hook: body (base plate + post), peg (with a stopper at its tip)

Articulated joints have limits, joint friction (a velocity motor with a
bounded force) and damping. `joint_range` is (closed, open) in joint units;
`spec.joint["start"]` is the start fraction of that range.
"""
from __future__ import annotations

import math

from bridgeact.runtime._pb import p
from bridgeact.runtime.shapes import Link, Shape, multibody, yaw_quat
def Built(*args, **kwargs):  # noqa: N802 - runtime.objects imports this module, so resolve late
    from bridgeact.runtime.objects import Built as _Built

    return _Built(*args, **kwargs)


from bridgeact.spec import ObjectSpec

T = 0.015  # carcass wall thickness
STANDOFF = 0.055  # handle bar centre in front of the door surface
DARK = (0.15, 0.15, 0.16, 1.0)
STEEL = (0.75, 0.76, 0.78, 1.0)
GLASS = (0.1, 0.12, 0.15, 1.0)

# per type: (door/drawer mass kg, joint friction N·m or N, joint damping)
JOINT_PHYSICS = {"oven": (1.5, 0.4, 0.2), "cabinet": (1.0, 0.3, 0.2), "drawer": (1.0, 3.0, 2.0)}


def _rgba(spec: ObjectSpec) -> tuple:
    return (*spec.color, 1.0)


def _carcass(X: float, Y: float, Z: float, floor: float, with_back: bool = True) -> list[Shape]:
    """Open-front box: bottom slab (0..floor), top, back, left, right."""
    hz = (Z - floor - T) / 2
    zc = floor + hz
    out = [Shape("box", (X / 2, Y / 2, floor / 2), (0, 0, floor / 2)),
           Shape("box", (X / 2, Y / 2, T / 2), (0, 0, Z - T / 2)),
           Shape("box", (X / 2, T / 2, hz), (0, Y / 2 - T / 2, zc)),
           Shape("box", (X / 2, T / 2, hz), (0, -(Y / 2 - T / 2), zc))]
    if with_back:
        out.append(Shape("box", (T / 2, Y / 2 - T, hz), (X / 2 - T / 2, 0, zc)))
    return out


def _bar_handle(axis: str, half_len: float) -> list[Shape]:
    """Handle shapes in the handle frame: bar along `axis` at the origin, two posts to +x (the door)."""
    post_half = (STANDOFF - 0.006) / 2
    if axis == "y":
        bar = Shape("box", (0.006, half_len, 0.006), (0, 0, 0), rgba=STEEL)
        posts = [Shape("box", (post_half, 0.005, 0.005), (0.006 + post_half, s * (half_len - 0.012), 0), rgba=STEEL)
                 for s in (1, -1)]
    else:
        bar = Shape("box", (0.006, 0.006, half_len), (0, 0, 0), rgba=STEEL)
        posts = [Shape("box", (post_half, 0.005, 0.005), (0.006 + post_half, 0, s * (half_len - 0.012)), rgba=STEEL)
                 for s in (1, -1)]
    return [bar, *posts]


def _finish_articulated(body: int, spec: ObjectSpec, cid: int, joint: int, rng: tuple[float, float]) -> None:
    mass, friction, damping = JOINT_PHYSICS[spec.type]
    del mass
    p.changeDynamics(body, joint, jointDamping=damping, lateralFriction=1.0, physicsClientId=cid)
    p.changeDynamics(body, joint + 1, lateralFriction=1.2, physicsClientId=cid)  # handle
    p.changeDynamics(body, -1, lateralFriction=spec.friction, physicsClientId=cid)
    start = float((spec.joint or {}).get("start", 0.0))
    q0 = rng[0] + start * (rng[1] - rng[0])
    p.resetJointState(body, joint, q0, physicsClientId=cid)
    # Joint friction: a velocity motor holding zero speed with a bounded force/torque.
    p.setJointMotorControl2(body, joint, p.VELOCITY_CONTROL, targetVelocity=0.0, force=friction,
                            physicsClientId=cid)


def _assemble(spec: ObjectSpec, cid: int, floor: float, moving: Link, handle: Link, rng: tuple[float, float],
              state: dict) -> Built:
    """Carcass + the moving part (link 0: door or drawer) + its handle (link 1) → a finished Built."""
    X, Y, Z = spec.size["x"], spec.size["y"], spec.size["z"]
    body = multibody(_carcass(X, Y, Z, floor), 0.0, [moving, handle], tuple(spec.position), yaw_quat(spec.yaw_deg),
                     _rgba(spec), cid)
    _finish_articulated(body, spec, cid, 0, rng)
    return Built(body, spec, Z, {"body": -1, moving.name: 0, "handle": 1}, joint=0, joint_range=rng, state=state)


def build_oven(spec: ObjectSpec, cid: int) -> Built:
    X, Y, Z = spec.size["x"], spec.size["y"], spec.size["z"]
    floor = 0.03
    hd = Z - floor - 0.005  # door height
    door = Link("door", [Shape("box", (0.01, Y / 2 - 0.005, hd / 2), (0, 0, hd / 2)),
                         Shape("box", (0.0015, Y / 2 - 0.06, hd / 2 - 0.06), (-0.0105, 0, hd / 2 - 0.01), rgba=GLASS)],
                JOINT_PHYSICS["oven"][0], -1, p.JOINT_REVOLUTE, (0, 1, 0), (-X / 2 - 0.01, 0, floor),
                limits=(-math.pi / 2, 0.0))
    handle = Link("handle", _bar_handle("y", min(0.09, Y / 2 - 0.03)), 0.1, 0, p.JOINT_FIXED,
                  pos=(-0.01 - STANDOFF, 0, hd - 0.035))
    return _assemble(spec, cid, floor, door, handle, (0.0, -math.pi / 2),
                     {"kind": "revolute", "hinge_axis": (0, 1, 0), "bar_axis": "y", "door_height": hd})


def build_cabinet(spec: ObjectSpec, cid: int) -> Built:
    X, Y, Z = spec.size["x"], spec.size["y"], spec.size["z"]
    floor = 0.02
    wd, hd = Y - 0.01, Z - 0.01
    door = Link("door", [Shape("box", (0.01, wd / 2, hd / 2), (0, wd / 2, 0.005 + hd / 2))],
                JOINT_PHYSICS["cabinet"][0], -1, p.JOINT_REVOLUTE, (0, 0, 1), (-X / 2 - 0.01, -Y / 2 + 0.005, 0),
                inertial_pos=(0, wd / 2, 0.005 + hd / 2), limits=(0.0, math.pi / 2))
    handle = Link("handle", _bar_handle("z", min(0.07, hd / 2 - 0.03)), 0.1, 0, p.JOINT_FIXED,
                  pos=(-0.01 - STANDOFF, wd - 0.035, min(0.55 * Z, 0.22)))
    return _assemble(spec, cid, floor, door, handle, (0.0, math.pi / 2),
                     {"kind": "revolute", "hinge_axis": (0, 0, 1), "bar_axis": "z", "door_width": wd})


def build_drawer(spec: ObjectSpec, cid: int) -> Built:
    X, Y, Z = spec.size["x"], spec.size["y"], spec.size["z"]
    floor = 0.02
    hf = Z - floor - 0.005  # front panel height
    d = X - 0.04  # tray depth
    wi = Y - 2 * T - 0.01  # tray width
    ht = 0.5 * (Z - floor - T)  # tray wall height
    travel = min(0.2, 0.75 * X)
    tray = [Shape("box", (0.01, Y / 2 - 0.005, hf / 2), (0, 0, hf / 2)),
            Shape("box", (d / 2, wi / 2, 0.004), (0.01 + d / 2, 0, 0.006)),
            Shape("box", (d / 2, 0.004, ht / 2), (0.01 + d / 2, wi / 2 - 0.004, ht / 2 + 0.002)),
            Shape("box", (d / 2, 0.004, ht / 2), (0.01 + d / 2, -(wi / 2 - 0.004), ht / 2 + 0.002)),
            Shape("box", (0.004, wi / 2, ht / 2), (0.01 + d - 0.004, 0, ht / 2 + 0.002))]
    drawer = Link("drawer", tray, JOINT_PHYSICS["drawer"][0], -1, p.JOINT_PRISMATIC, (-1, 0, 0),
                  (-X / 2 - 0.01, 0, floor), inertial_pos=(0.01 + d / 2, 0, ht / 2), limits=(0.0, travel))
    handle = Link("handle", _bar_handle("y", min(0.08, Y / 2 - 0.03)), 0.1, 0, p.JOINT_FIXED,
                  pos=(-0.01 - STANDOFF, 0, hf - 0.035))
    # the tray's inside in the drawer link's frame: x (front to back), |y| half width, z top of its walls
    tray_box = {"x": (0.01, 0.01 + d), "half_y": wi / 2 - 0.008, "z": (0.0, ht + 0.002)}
    return _assemble(spec, cid, floor, drawer, handle, (0.0, travel),
                     {"kind": "prismatic", "axis": (-1, 0, 0), "bar_axis": "y", "tray": tray_box})


# --- button -------------------------------------------------------------------
BUTTON_TRAVEL = 0.01  # m of cap travel
BUTTON_SWITCH = 0.006  # m of depression at the switch point
SPRING_F0, SPRING_K = 1.5, 250.0  # N preload, N/m


def _button_monitor(b: Built, cid: int) -> None:
    q = p.getJointState(b.body, 0, physicsClientId=cid)[0]
    depression = max(0.0, -q)
    st = b.state
    st["depression"] = depression
    st["max_depression"] = max(st.get("max_depression", 0.0), depression)
    if depression >= st["switch_m"] and not st["pressed"]:
        st["pressed"] = True
    # Spring: a motor pushing the cap up with force F0 + k·x (re-set at the monitor rate).
    p.setJointMotorControl2(b.body, 0, p.VELOCITY_CONTROL, targetVelocity=0.2,
                            force=SPRING_F0 + SPRING_K * depression, physicsClientId=cid)


def build_button(spec: ObjectSpec, cid: int) -> Built:
    r, h = spec.size["radius"], spec.size["height"]
    hb = 0.6 * h
    hc = h - hb
    cap = Link("cap", [Shape("cylinder", (0.65 * r, hc), (0, 0, hc / 2))], 0.02, -1, p.JOINT_PRISMATIC,
               (0, 0, 1), (0, 0, hb), limits=(-BUTTON_TRAVEL, 0.0))
    x, y, z = spec.position
    body = multibody([Shape("cylinder", (r, hb), (0, 0, hb / 2), rgba=DARK)], 0.0, [cap], (x, y, z),
                     yaw_quat(spec.yaw_deg), _rgba(spec), cid)
    p.changeDynamics(body, 0, jointDamping=0.5, lateralFriction=1.0, physicsClientId=cid)
    b = Built(body, spec, h, {"body": -1, "cap": 0}, joint=0, joint_range=(0.0, -BUTTON_TRAVEL),
              monitor=_button_monitor,
              state={"pressed": False, "switch_m": BUTTON_SWITCH, "travel_m": BUTTON_TRAVEL,
                     "max_depression": 0.0, "depression": 0.0, "cap_top_local": (0, 0, h)})
    _button_monitor(b, cid)
    return b


# --- hook -------------------------------------------------------------------------
PEG_HALF = 0.006  # peg half thickness
STOPPER_H = 0.016  # stopper top above the peg centre


def build_hook(spec: ObjectSpec, cid: int) -> Built:
    H, L = spec.size["height"], spec.size["peg_length"]
    post = 0.0125
    base = [Shape("box", (0.06, 0.06, 0.005), (0.02, 0, 0.005)),
            Shape("box", (post, post, (H - 0.01) / 2), (0, 0, 0.01 + (H - 0.01) / 2))]
    peg = Link("peg", [Shape("box", (L / 2, PEG_HALF, PEG_HALF), (-L / 2, 0, 0)),
                       Shape("box", (0.005, PEG_HALF, STOPPER_H / 2), (-L + 0.005, 0, STOPPER_H / 2))],
               0.05, -1, p.JOINT_FIXED, pos=(-post, 0, H - 0.05))
    x, y, z = spec.position
    body = multibody(base, 0.0, [peg], (x, y, z), yaw_quat(spec.yaw_deg), _rgba(spec), cid)
    p.changeDynamics(body, 0, lateralFriction=0.8, physicsClientId=cid)
    return Built(body, spec, H, {"body": -1, "peg": 0},
                 state={"peg_length": L, "peg_dir_local": (-1, 0, 0), "peg_half": PEG_HALF,
                        "stopper_h": STOPPER_H, "post_half": post})


BUILDERS = {"oven": build_oven, "cabinet": build_cabinet, "drawer": build_drawer,
            "button": build_button, "hook": build_hook}
