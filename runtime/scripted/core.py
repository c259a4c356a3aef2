"""Scripted demonstrator core: script runner behaviour, commands, embodiments, geometry.

An op script is a generator `script(sc, step)` that yields commands (`Move`,
`Gripper`, `Wait`) and raises `ScriptFailure(reason)` when the op cannot be
done. `ScriptBehaviour` runs one script as a non-blocking py-trees behaviour:
`initialise` starts the generator (sends the first command), `update` polls
the running command and advances the script when it is done. All motion goes
through the world's Ruckig `PoseController` (via `RobotInterface.move_to`),
whatever the embodiment — the Franka (IK to joints) or the floating hand
(constraint-driven free base).

The demonstrator is privileged: scripts read object poses, part frames and
joint states from the simulator (`sc.world`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Generator, Iterator

import numpy as np
import py_trees
from py_trees.common import Status
from scipy.spatial.transform import Rotation

from bridgeact.runtime.control import Unreachable
from bridgeact.runtime.props_state import part_frame
from bridgeact.runtime.shapes import link_frame
from bridgeact.spec import Step
from bridgeact.skills.poses import flip, frame, offset, rotated_about, top_down, translated  # noqa: F401 (the scripted ops import these from here)

rotate_about = rotated_about  # the scripted skills' name for it


class ScriptFailure(RuntimeError):
    pass


# --- embodiments ------------------------------------------------------------------------
@dataclass(frozen=True)
class Embodiment:
    name: str  # "franka" | "hand"
    max_width_m: float = 0.08
    tip_offset_m: float = 0.011  # fingertip beyond the TCP along the approach axis
    palm_clear_m: float = 0.035  # palm starts this far behind the TCP
    checks_reach: bool = True  # the Franka must pick IK-reachable wrist flips
    speed: float = 1.0  # velocity scale of free-space moves
    handle_pitch_deg: float = 0.0  # approach handles tilted this much downward (wrist range)


EMBODIMENTS = {"franka": Embodiment("franka", handle_pitch_deg=60.0),
               "hand": Embodiment("hand", checks_reach=False, handle_pitch_deg=20.0)}


# --- script context ---------------------------------------------------------------------
@dataclass
class ScriptContext:
    world: Any  # runtime.world.World (privileged)
    robot: Any  # runtime.interface.RobotInterface
    emb: Embodiment
    steps: list[Step]
    held: str | None = None
    T_ee_obj: np.ndarray | None = None  # held object's base frame in the TCP frame at grasp time
    grasp_style: str | None = None
    events: list[str] = field(default_factory=list)

    @property
    def cid(self) -> int:
        return self.world.cid

    def next_use(self, i: int, oid: str) -> Step | None:
        """The first step after i that uses `oid` (as tool or target)."""
        for s in self.steps[i + 1:]:
            if oid in (s.tool, s.target):
                return s
        return None


# --- commands -------------------------------------------------------------------------------
class Command:
    def start(self, sc: ScriptContext) -> None: ...

    def done(self, sc: ScriptContext) -> bool:
        return True


class Move(Command):
    """Move the TCP to T (world). `blend`: done once the commanded pose is within blend metres
    (for via points); `timeout`: give up waiting after that many seconds (contact moves)."""

    def __init__(self, T: np.ndarray, speed: float = 1.0, tol: float = 0.006, blend: float | None = None,
                 timeout: float = 8.0, check: bool = True) -> None:
        self.T, self.speed, self.tol, self.blend, self.timeout, self.check = T, speed, tol, blend, timeout, check

    def start(self, sc: ScriptContext) -> None:
        self.t0 = sc.robot.sim_time
        c = sc.world.controller
        c.set_speed(self.speed * sc.emb.speed)
        if self.check and sc.emb.checks_reach and not reachable(sc, self.T):
            # pybullet's IK misses some reachable poses from far seeds; the controller tracks
            # incrementally from the current joints, so go anyway and let the op's check judge.
            sc.events.append(f"IK pre-check failed at {np.round(self.T[:3, 3], 3).tolist()}")
        c.set_target(self.T, check=False)

    def done(self, sc: ScriptContext) -> bool:
        c = sc.world.controller
        if self.blend is not None:
            C = c.commanded()
            if np.linalg.norm(C[:3, 3] - self.T[:3, 3]) < self.blend and rot_dist(C, self.T) < 0.1:
                return True
        if c.done and c.tracking_error_m() < self.tol:
            return True
        return sc.robot.sim_time - self.t0 > self.timeout


class Gripper(Command):
    def __init__(self, width: float, wait: float = 0.5) -> None:
        self.width, self.wait = width, wait

    def start(self, sc: ScriptContext) -> None:
        self.t0 = sc.robot.sim_time
        sc.robot.set_gripper(self.width)

    def done(self, sc: ScriptContext) -> bool:
        return sc.robot.sim_time - self.t0 >= self.wait


class Wait(Command):
    def __init__(self, seconds: float) -> None:
        self.seconds = seconds

    def start(self, sc: ScriptContext) -> None:
        self.t0 = sc.robot.sim_time

    def done(self, sc: ScriptContext) -> bool:
        return sc.robot.sim_time - self.t0 >= self.seconds


Script = Generator[Command, None, None]


class ScriptBehaviour(py_trees.behaviour.Behaviour):
    """Runs one op script: initialise starts it, update polls the current command."""

    def __init__(self, name: str, sc: ScriptContext, fn: Callable[[ScriptContext, Step, int], Script],
                 step: Step, index: int) -> None:
        super().__init__(name=name)
        self.sc, self.fn, self.step_spec, self.index = sc, fn, step, index
        self.gen: Iterator[Command] | None = None
        self.cmd: Command | None = None

    def initialise(self) -> None:
        self.gen = self.fn(self.sc, self.step_spec, self.index)
        self.cmd = None
        self.result: Status | None = None
        self._advance()

    def _advance(self) -> None:
        try:
            self.cmd = next(self.gen)
            self.cmd.start(self.sc)
            self.feedback_message = type(self.cmd).__name__
        except StopIteration:
            self.result = Status.SUCCESS
        except (ScriptFailure, Unreachable) as e:
            self.feedback_message = str(e)
            self.result = Status.FAILURE

    def update(self) -> Status:
        if self.result is not None:
            return self.result
        try:
            while self.result is None and self.cmd is not None and self.cmd.done(self.sc):
                self._advance()
        except Exception as e:  # noqa: BLE001 - a crashing script fails its step, never the tree
            self.feedback_message = f"{type(e).__name__}: {e}"
            return Status.FAILURE
        return self.result or Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID:
            self.sc.world.controller.hold()


# --- geometry ----------------------------------------------------------------------------------
def rot_dist(A: np.ndarray, B: np.ndarray) -> float:
    return float(Rotation.from_matrix(A[:3, :3].T @ B[:3, :3]).magnitude())


def _ik_ok(res) -> bool:
    return res.within_limits and res.pos_err_m < 4e-3 and res.rot_err_rad < 0.03


def reachable(sc: ScriptContext, T: np.ndarray) -> bool:
    """IK finds T from the current joints, or from one of a few typical arm configurations."""
    from bridgeact.runtime.robot import HOME_Q

    robot = sc.world.robot
    seeds = [None, HOME_Q, HOME_Q + np.array([0, 0.6, 0, 0.8, 0, -0.2, 0]),
             HOME_Q + np.array([0, 0.3, 0, 0.3, 0, 0.8, 0])]
    return any(_ik_ok(robot.ik(T, q_seed=s, iters=8)) for s in seeds)


def choose_flip(sc: ScriptContext, T: np.ndarray, also: list[np.ndarray] | None = None,
                path_to: Callable[[np.ndarray], np.ndarray] | None = None) -> np.ndarray:
    """Of T and its 180° flip, the one the embodiment reaches best (Franka: IK closest to the
    home wrist; hand: closest to the current orientation). `also` are poses that must stay
    reachable with the same flip (e.g. the end of a door arc). `path_to(T)`: the first pose the
    arm moves to with T's orientation (e.g. the pregrasp); when the arm cannot track the straight move
    there from where it is commanded now with the chosen flip (a joint runs into its limit on the
    way) and can with the other, the other is taken."""
    cands = [T, flip(T)]
    if not sc.emb.checks_reach:
        cur = sc.robot.commanded_tcp()
        return min(cands, key=lambda c: rot_dist(c, cur))
    from bridgeact.runtime.robot import HOME_Q

    robot = sc.world.robot
    best, best_cost = None, np.inf
    for k, c in enumerate(cands):
        res = robot.ik(c, q_seed=HOME_Q, iters=8)
        cost = abs(res.q[6] - HOME_Q[6]) + (0.0 if reachable(sc, c) else 100.0)
        for extra in also or []:
            if not reachable(sc, extra if k == 0 else flip(extra)):
                cost += 50.0
        if cost < best_cost:
            best, best_cost = c, cost
    if path_to is not None:
        other = cands[1] if best is cands[0] else cands[0]
        if not trackable(sc, path_to(best)) and trackable(sc, path_to(other)):
            sc.events.append("the other flip: the arm could not track the move with the first")
            return other
    return best


LIMIT_MARGIN_RAD = 0.03
CARRY_Z_M = 0.25  # a move the arm cannot track straight goes up to at least this height, across, down


def carry(sc: ScriptContext, T: np.ndarray, speed: float, held: str | None = None,
          **kw: Any) -> Iterator[Command]:
    """Move to T: straight when the arm can track it (`trackable`) and the `held` object's way there
    passes no other object below its bottom; else up (to CARRY_Z_M, or over the objects in the way),
    across there already turned to T's orientation, and down onto T."""
    C = sc.robot.commanded_tcp()
    over_z = over_obstacles(sc, held, C, T) if held is not None else None
    if over_z is None and (not sc.emb.checks_reach or trackable(sc, T)):
        yield Move(T, speed=speed, **kw)
        return
    h = max(C[2, 3], T[2, 3], CARRY_Z_M if over_z is None else over_z)
    up, over = C.copy(), T.copy()
    up[2, 3] = over[2, 3] = h
    sc.events.append(f"carried over the top at z {h:.2f} m")
    yield Move(up, speed=speed, blend=0.02)
    yield Move(over, speed=speed, blend=0.02)
    yield Move(T, speed=speed, **kw)


def over_obstacles(sc: ScriptContext, held: str, C: np.ndarray, T: np.ndarray) -> float | None:
    """The TCP height that carries `held` 3 cm over every other object its straight way from the TCP at C
    to T passes (within its footprint + 3 cm, in xy), when one of them stands higher than the held
    object's bottom on the way; else None."""
    from bridgeact.spec import footprint_radius

    b = sc.world.objects[held]
    lo, _ = aabb(sc, held)
    below = C[2, 3] - lo[2]  # the held object's bottom below the TCP
    c0 = centre_xy(sc, held)
    c1 = c0 + (T[:2, 3] - C[:2, 3])
    reach = footprint_radius(b.spec.type, b.spec.size) + 0.03
    t = np.linspace(0.0, 1.0, 24)[:, None]
    path = c0 + t * (c1 - c0)
    bottom = min(C[2, 3], T[2, 3]) - below
    tops = []
    for oid in sc.world.objects:
        if oid == held:
            continue
        olo, ohi = sc.world.object_aabb(oid)
        half = (ohi[:2] - olo[:2]) / 2
        d = np.abs(path - (olo[:2] + ohi[:2]) / 2) - half  # per-axis gap to the object's box
        if np.min(np.linalg.norm(np.maximum(d, 0.0), axis=1)) < reach and ohi[2] > bottom:
            tops.append(float(ohi[2]))
    return None if not tops else max(tops) + 0.03 + below


def path_trackable(sc: ScriptContext, poses: list[np.ndarray]) -> bool:
    """Whether the controller could follow closely spaced `poses` in order (e.g. a tilt) once at the
    first: IK at the first from the usual starts, then each next from the last joints, off the limits."""
    from bridgeact.runtime.robot import HOME_Q

    robot = sc.world.robot
    starts = [HOME_Q, HOME_Q + np.array([0, 0.6, 0, 0.8, 0, -0.2, 0]), HOME_Q + np.array([0, 0.3, 0, 0.3, 0, 0.8, 0])]
    for q0 in starts:
        res = robot.ik(poses[0], q_seed=q0, iters=8)
        if not _ik_ok(res):
            continue
        q, good = res.q, True
        for T in poses[1:]:
            step = robot.ik(T, q_seed=q, iters=3)
            off = np.any(step.q < robot.q_low + LIMIT_MARGIN_RAD) or np.any(step.q > robot.q_high - LIMIT_MARGIN_RAD)
            if off or step.pos_err_m > 5e-3 or step.rot_err_rad > 0.05 or np.abs(step.q - q).max() > 0.6:
                good = False
                break
            q = step.q
        if good:
            return True
    return False


def trackable(sc: ScriptContext, T_goal: np.ndarray, n: int = 12) -> bool:
    """Whether the controller can follow the straight move (position lerp, rotation slerp) from the
    commanded TCP to T_goal: IK along it, each step seeded with the last, keeps every joint off its
    limits and ends on the goal (as PoseController.step tracks a Ruckig path)."""
    from scipy.spatial.transform import Slerp

    robot = sc.world.robot
    T0 = sc.robot.commanded_tcp()
    slerp = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([T0[:3, :3], T_goal[:3, :3]])))
    q = robot.q_cmd.copy()
    for k in range(1, n + 1):
        a = k / n
        T = np.eye(4)
        T[:3, :3] = slerp([a]).as_matrix()[0]
        T[:3, 3] = (1 - a) * T0[:3, 3] + a * T_goal[:3, 3]
        res = robot.ik(T, q_seed=q, iters=3)
        q = res.q
        if np.any(q < robot.q_low + LIMIT_MARGIN_RAD) or np.any(q > robot.q_high - LIMIT_MARGIN_RAD):
            return False
    return res.pos_err_m < 5e-3 and res.rot_err_rad < 0.05


def obstacle_boxes(sc: ScriptContext, ignore: str | tuple[str, ...]) -> list[tuple[float, float, float, float, float]]:
    """Every other object's AABB as an upright box (cx, cy, half_x, half_y, top_z), for clearance.py."""
    ignore = (ignore,) if isinstance(ignore, str) else ignore
    out = []
    for oid in sc.world.objects:
        if oid not in ignore:
            lo, hi = sc.world.object_aabb(oid)
            out.append((float(lo[0] + hi[0]) / 2, float(lo[1] + hi[1]) / 2, float(hi[0] - lo[0]) / 2,
                        float(hi[1] - lo[1]) / 2, float(hi[2])))
    return out


def base_frame(sc: ScriptContext, oid: str) -> np.ndarray:
    b = sc.world.objects[oid]
    return link_frame(b.body, -1, sc.cid)


def aabb(sc: ScriptContext, oid: str) -> tuple[np.ndarray, np.ndarray]:
    return sc.world.object_aabb(oid)


def centre_xy(sc: ScriptContext, oid: str) -> np.ndarray:
    lo, hi = aabb(sc, oid)
    return (lo[:2] + hi[:2]) / 2


def part(sc: ScriptContext, oid: str, name: str) -> np.ndarray:
    return part_frame(sc.world, oid, name)


def held_object_pose(sc: ScriptContext) -> np.ndarray:
    return base_frame(sc, sc.held)


def tcp_for_object(sc: ScriptContext, T_obj_goal: np.ndarray) -> np.ndarray:
    """TCP pose that puts the held object's base frame at T_obj_goal (rigid grasp)."""
    T_ee_obj = np.linalg.inv(sc.robot.tcp()) @ held_object_pose(sc)  # current, slip-corrected
    return T_obj_goal @ np.linalg.inv(T_ee_obj)


def require_held(sc: ScriptContext, oid: str) -> None:
    if sc.held != oid:
        raise ScriptFailure(f"`{oid}` is not in the hand (holding {sc.held or 'nothing'})")
    if not sc.world.in_gripper(oid):
        raise ScriptFailure(f"grasp of `{oid}` was lost")


def home_yaw() -> float:
    return -np.pi / 2  # the Franka's home closing axis points along −y


def free_yaws() -> list[float]:
    """Closing yaws to try, in order, for a top-down pose whose yaw is free: home, ±45°, 90° from it."""
    return [home_yaw() + np.radians(a) for a in (0.0, 45.0, -45.0, 90.0)]
