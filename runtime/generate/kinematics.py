"""The Franka's kinematics for the generator's reachability check: batched forward kinematics and
damped-least-squares IK in numpy, on the kinematic chain read once from pybullet's Panda URDF.

The chain (each arm joint's fixed offset from its parent at q = 0, its axis, the TCP's offset from
link 7, the joint limits) is read in a pybullet DIRECT client — no physics, no stepping — and then
every pose is solved in numpy, many at once: a generator round checks the key poses of hundreds of
scenes in one call. Each pose's answer depends on that pose alone (element-wise arithmetic), so a
scene's check is the same whatever else is in the batch.

Frames as in `runtime.robot`: T_world_ee is the TCP (panda_grasptarget, link 11), base at the origin.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from bridgeact.runtime.robot import ARM_JOINTS, HOME_Q, TCP_LINK

POS_TOL_M = 3e-3  # a pose is reached when the TCP is this close ...
ROT_TOL_RAD = 0.03  # ... and turned this little from it
ITERS = 40
DAMPING = 0.03
MAX_STEP_RAD = 0.35  # per-iteration joint step cap (keeps DLS from jumping across limits)
# IK starts: home, and two typical working configurations (reaching low/far, wrist turned)
SEEDS = np.stack([HOME_Q, HOME_Q + np.array([0, 0.6, 0, 0.8, 0, -0.2, 0]),
                  HOME_Q + np.array([0, 0.3, 0, 0.3, 0, 0.8, 0])])


@dataclass(frozen=True)
class Chain:
    offsets: np.ndarray  # (7, 4, 4): joint j's frame in joint j-1's frame (j = 0: in the base) at q = 0
    axes: np.ndarray  # (7, 3): each joint's axis in its own frame
    tcp: np.ndarray  # (4, 4): the TCP in joint 7's frame
    low: np.ndarray  # (7,) joint limits
    high: np.ndarray


def _pose(pos, quat) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat(quat).as_matrix()
    T[:3, 3] = pos
    return T


@lru_cache(maxsize=1)
def chain() -> Chain:
    """Read the Panda's chain from its URDF in a pybullet DIRECT client (once per process)."""
    from bridgeact.runtime._pb import p, pybullet_data, quiet

    with quiet():
        cid = p.connect(p.DIRECT)
    try:
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=cid)
        body = p.loadURDF("franka_panda/panda.urdf", useFixedBase=True, physicsClientId=cid)
        for j in range(p.getNumJoints(body, physicsClientId=cid)):
            p.resetJointState(body, j, 0.0, physicsClientId=cid)
        frames = [np.eye(4)]
        for j in ARM_JOINTS:
            ls = p.getLinkState(body, j, computeForwardKinematics=True, physicsClientId=cid)
            frames.append(_pose(ls[4], ls[5]))
        ls = p.getLinkState(body, TCP_LINK, computeForwardKinematics=True, physicsClientId=cid)
        tcp = np.linalg.inv(frames[-1]) @ _pose(ls[4], ls[5])
        info = [p.getJointInfo(body, j, physicsClientId=cid) for j in ARM_JOINTS]
    finally:
        p.disconnect(cid)
    offsets = np.stack([np.linalg.inv(frames[j]) @ frames[j + 1] for j in range(7)])
    axes = np.array([i[13] for i in info], float)
    if not np.allclose(axes, [0.0, 0.0, 1.0]):
        raise RuntimeError("the Panda URDF's arm joints no longer all turn about z; update kinematics.fk")
    return Chain(offsets, axes, tcp, np.array([i[8] for i in info]), np.array([i[9] for i in info]))


def fk(q: np.ndarray, with_joints: bool = False):
    """q (B, 7) → T_world_ee (B, 4, 4); with_joints: also each joint's origin (B, 7, 3) and axis (B, 7, 3).

    Every Panda joint turns about its own z axis (checked when the chain is read)."""
    ch = chain()
    B = len(q)
    R = np.broadcast_to(np.eye(3), (B, 3, 3))
    t = np.zeros((B, 3))
    origins, axes = [], []
    c, s = np.cos(q), np.sin(q)
    for j in range(7):
        off = ch.offsets[j]
        t = t + np.einsum("nij,j->ni", R, off[:3, 3])
        R = np.einsum("nij,jk->nik", R, off[:3, :3])
        if with_joints:
            origins.append(t)
            axes.append(R[:, :, 2])
        x, y = R[:, :, 0].copy(), R[:, :, 1]
        cj, sj = c[:, j, None], s[:, j, None]
        R = np.stack([cj * x + sj * y, cj * y - sj * x, R[:, :, 2]], axis=2)
    T = np.zeros((B, 4, 4))
    T[:, :3, 3] = t + np.einsum("nij,j->ni", R, ch.tcp[:3, 3])
    T[:, :3, :3] = np.einsum("nij,jk->nik", R, ch.tcp[:3, :3])
    T[:, 3, 3] = 1.0
    if with_joints:
        return T, np.stack(origins, 1), np.stack(axes, 1)
    return T


def _rot_error(Rt: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(B, 3, 3) target and current rotations → the DLS rotation error (B, 3) (half the sum of the
    columns' cross products: the rotation vector for small errors) and the angle between them (B,)."""
    e = 0.5 * np.cross(R, Rt, axis=1).sum(axis=2)
    cos = np.clip((np.einsum("nij,nij->n", Rt, R) - 1.0) / 2.0, -1.0, 1.0)
    return e, np.arccos(cos)


def _dls(tgt: np.ndarray, q: np.ndarray, group: np.ndarray, iters: int) -> tuple[np.ndarray, np.ndarray]:
    """Damped least squares for targets (N, 4, 4) from starts q (N, 7), joints clipped to their limits
    every iteration; rows stop once converged or once another row of their `group` (N,) converged.
    → (converged (N,), q (N, 7))."""
    ch = chain()
    q = q.copy()
    ok = np.zeros(len(q), bool)
    solved = np.zeros(int(group.max()) + 1 if len(group) else 0, bool)
    active = np.arange(len(q))
    eye6 = (DAMPING ** 2) * np.eye(6)
    for _ in range(iters + 1):
        if len(active) == 0:
            break
        qa, ta = q[active], tgt[active]
        T, o, a = fk(qa, with_joints=True)
        e_pos = ta[:, :3, 3] - T[:, :3, 3]
        e_rot, ang = _rot_error(ta[:, :3, :3], T[:, :3, :3])
        done = (np.linalg.norm(e_pos, axis=1) < POS_TOL_M) & (ang < ROT_TOL_RAD)
        ok[active[done]] = True
        solved[group[active[done]]] = True
        keep = ~done & ~solved[group[active]]
        active, qa, T, o, a = active[keep], qa[keep], T[keep], o[keep], a[keep]
        e = np.concatenate([e_pos[keep], e_rot[keep]], axis=1)
        J = np.concatenate([np.cross(a, T[:, None, :3, 3] - o), a], axis=2).transpose(0, 2, 1)  # (N, 6, 7)
        JJt = np.einsum("nik,njk->nij", J, J) + eye6
        dq = np.einsum("nki,nk->ni", J, np.linalg.solve(JJt, e[..., None])[..., 0])
        q[active] = np.clip(qa + np.clip(dq, -MAX_STEP_RAD, MAX_STEP_RAD), ch.low, ch.high)
    return ok, q


def solve(targets: np.ndarray, iters: int = ITERS, with_q: bool = False):
    """Which T_world_ee targets (B, 4, 4) the arm reaches within its joint limits: (B,) bool (with_q: and
    a solution (B, 7) of each reached one).

    Damped least squares from each of `SEEDS`; a target is reached if any start converges to
    POS_TOL_M / ROT_TOL_RAD.
    """
    B, S = len(targets), len(SEEDS)
    tgt = np.repeat(np.asarray(targets, float).reshape(-1, 4, 4), S, axis=0)  # (B·S, 4, 4)
    ok, q = _dls(tgt, np.tile(SEEDS, (B, 1)), np.repeat(np.arange(B), S), iters)
    ok = ok.reshape(B, S)
    reached = ok.any(axis=1)
    if not with_q:
        return reached
    first = np.argmax(ok, axis=1)
    return reached, q.reshape(B, S, 7)[np.arange(B), first]


TRACK_ITERS = 8  # a tracked step may take this many iterations from the last step's joints
TRACK_JUMP_RAD = 0.6  # ... and move no joint more than this


def solve_paths(paths: np.ndarray) -> np.ndarray:
    """Which paths (P, K, 4, 4) of closely spaced poses the arm can track: the first pose solved as in
    `solve`, each next one from the last one's joints in a few iterations with no joint jumping (the
    controller follows a path by IK from its current joints, so it cannot change branch on the way)."""
    P, K = paths.shape[:2]
    ok, q = solve(paths[:, 0], with_q=True)
    for k in range(1, K):
        step_ok, q_next = _dls(paths[:, k], q, np.arange(P), TRACK_ITERS)
        ok &= step_ok & (np.abs(q_next - q).max(axis=1) < TRACK_JUMP_RAD)
        q = q_next
    return ok
