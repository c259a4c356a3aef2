"""`keypoint`: the straight-line keypoint baseline (not a learned model).

For each op it places a few hand-written keypoints (lift point, above-target
point, contact point, goal point) computed from the grounded query points and
the op's parameters alone, and moves the rigid set of manipulated queries along
straight segments between them over the T frames of the horizon (pour adds a
tilt about the lip at the last frame). It is the comparison baseline for the
flow model.
Frames: world, metres; the robot base is at the origin.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from bridgeact.geometry.articulation import ARC_STEP_RAD, BOTTOM_PULL_FRACTION, arc_frames, door_state, door_turn, is_hinged
from bridgeact.flow.base import HORIZON, FlowPredictor, FlowQuery
from bridgeact.geometry.shapes import across_long_axis, bottom_f, footprint, knife_parts, pour_lip, push_contact, push_direction, support_height, toward_robot
from bridgeact.spec.ops import AFFORDANCES, DRAWER_TRAVEL_M, affordance_params


def _polyline(n_frames: int, keypoints: list[np.ndarray]) -> np.ndarray:
    """Keypoints (each (3,)) → (T, 3): one frame per keypoint when counts match, else equal arc steps."""
    k = np.stack([np.asarray(p, dtype=float) for p in keypoints])
    if len(k) == n_frames:  # one frame per keypoint: no corner cutting
        return k.copy()
    seg = np.linalg.norm(np.diff(k, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] < 1e-9:
        return np.repeat(k[:1], n_frames, axis=0)
    u = np.linspace(0.0, s[-1], n_frames)
    return np.stack([np.interp(u, s, k[:, d]) for d in range(3)], axis=1)


class KeypointFlow(FlowPredictor):
    name = "keypoint"
    closed_loop_replans = 4  # each prediction is the whole motion

    def __init__(self, horizon: int = HORIZON, carry_clearance_m: float = 0.06) -> None:
        self.horizon = horizon
        self.clearance = carry_clearance_m

    def plan(self, q: FlowQuery) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """→ tool path (T, 3), target path (T, 3) as translations, and per-frame tool rotations (T, 3, 3)."""
        T = self.horizon
        p = affordance_params(q.op, q.params) if q.op in AFFORDANCES else dict(q.params)  # the spec's defaults
        tool, tgt = q.tool, q.target
        ct, cg = tool.mean(0), tgt.mean(0)
        top, bottom = float(np.percentile(tgt[:, 2], 95)), float(tool[:, 2].min())
        zero = np.zeros(3)
        still = np.zeros((T, 3))
        rot = np.repeat(np.eye(3)[None], T, axis=0)
        if q.op == "pickup":
            path = _polyline(T, [zero, np.array([0.0, 0.0, float(p["height_m"])])])
            return path, path, rot
        if q.op == "place":
            carry = max(top + self.clearance, bottom + 0.03) - bottom
            d = np.array([cg[0] - ct[0], cg[1] - ct[1], 0.0])
            goal_z, hollow = support_height(tgt)  # on top of a plate, onto the floor of a bowl
            kps = [zero, [0, 0, carry], d + [0, 0, carry], d + [0, 0, goal_z + (0.015 if hollow else 0.012) - bottom]]
            return _polyline(T, kps), still, rot
        if q.op in ("open", "close") and is_hinged(q.text):
            # a door: the held handle (the pads' centroid ct) turns about the hinge seen in the
            # object's points; the hand turns with it (rot[t] = R_t about the hinge line)
            state = (q.context["hinge"], float(q.context["door_angle"])) if "hinge" in q.context \
                else door_state(np.asarray(q.context.get("target_points", tgt)), ct)
            if state is not None:
                hinge, angle = state
                frac = float(p["fraction"])
                if q.op == "open" and hinge.kind == "bottom":  # pulled this far; pushed down the rest
                    frac = min(frac, BOTTOM_PULL_FRACTION)
                turn = door_turn(q.op, frac, angle)
                n = max(T, int(np.ceil(turn / ARC_STEP_RAD)) + 1)  # more frames than the horizon on an arc
                pos, rot = arc_frames(ct, hinge, turn, n, opening=q.op == "open")
                path = pos - ct
                return path, path, rot
        if q.op in ("open", "pull", "close"):
            u = toward_robot(cg) * (-1.0 if q.op == "close" else 1.0)
            dist = float(p["distance_m"]) if q.op == "pull" else DRAWER_TRAVEL_M
            path = _polyline(T, [zero, u * dist])
            return path, path, rot
        if q.op == "push":
            u = push_direction(p["direction"], cg)
            contact = push_contact(tgt, u)
            dist = float(p["distance_m"])
            above = contact + [0, 0, 0.08]
            kps = [zero, above - ct, contact - ct, contact + u * dist - ct]
            return _polyline(T, kps), np.stack([zero, zero, zero, u * dist])[:T], rot
        if q.op == "press":
            pad = float(tool[:, 2].min())
            dz = top - pad
            kps = [zero, [cg[0] - ct[0], cg[1] - ct[1], dz + 0.05], [cg[0] - ct[0], cg[1] - ct[1], dz + 0.005],
                   [cg[0] - ct[0], cg[1] - ct[1], dz - 0.015]]
            return _polyline(T, kps), still, rot
        if q.op == "cut":
            u, hc, blade = knife_parts(tool)
            if blade.sum() < 3:  # no blade seen: bring the tool's centre over the fruit, then down
                tip = float(tool[:, 2].min())
                d = np.array([cg[0] - ct[0], cg[1] - ct[1], 0.0])
                kps = [zero, d + [0, 0, top + 0.04 - tip], d + [0, 0, top + 0.01 - tip], d + [0, 0, bottom_f(tgt) - tip]]
                return _polyline(T, kps), still, rot
            # the blade's point at 55 % of its length goes over the fruit's centre (the blade turned
            # across an elongated fruit), just above its top, then down through it to its bottom
            bs = (tool[blade, :2] - hc[:2]) @ u[:2]
            # the knife rests on its edge: its lowest seen point stands for the edge's height
            pivot = np.array([*(hc[:2] + u[:2] * (bs.min() + 0.55 * np.ptp(bs))), float(tool[:, 2].min())])
            cf, _ = footprint(tgt)
            Rz = Rotation.from_rotvec([0.0, 0.0, across_long_axis(u, tgt)]).as_matrix()
            path = np.zeros((T, 3))
            goals = [top + 0.05, top + 0.012, bottom_f(tgt) - 0.003]
            for t in range(1, T):
                z = goals[min(len(goals) - 1, t - 1 + max(0, len(goals) - (T - 1)))]
                rot[t] = Rz
                path[t] = np.array([cf[0], cf[1], z]) + Rz @ (ct - pivot) - ct  # pivot → goal, turned by Rz
            return path, still, rot
        if q.op == "hang_on" and "tool_points" in q.context and "target_points" in q.context:
            # the held mug's ring threaded over the hook's peg, from the whole grounded sets
            from bridgeact.geometry.hang import hang_keypoints, mug_handle, peg_geometry

            try:
                H = mug_handle(np.asarray(q.context["tool_points"]))
                P = peg_geometry(np.asarray(q.context["target_points"]))
            except (ValueError, IndexError):  # no ring or no peg in the points: the plain keypoints below
                H = None
            if H is not None:
                goals = hang_keypoints(H, P)  # (hole goal, yaw) per frame after the first
                path = np.zeros((T, 3))
                for t in range(1, T):
                    g, yaw = goals[min(len(goals) - 1, t - 1 + max(0, len(goals) - (T - 1)))]
                    rot[t] = Rotation.from_rotvec([0.0, 0.0, yaw]).as_matrix()
                    path[t] = g + rot[t] @ (ct - H.hole) - ct  # points p → goal + R (p − hole)
                return path, still, rot
        if q.op == "hang_on":
            peg = tgt[np.argmax(tgt @ np.r_[toward_robot(cg)[:2], 0.0] + 0.5 * tgt[:, 2])]  # peg tip
            u = toward_robot(cg)
            d = peg - ct
            kps = [zero, d + u * 0.08 + [0, 0, 0.03], d + [0, 0, 0.03], d - u * 0.03 - [0, 0, 0.0]]
            return _polyline(T, kps), still, rot
        if q.op == "pour":
            # lift straight up, carry the lip over the target (starting to tilt), tilt about the lip
            angle = np.radians(float(p["angle_deg"]))
            lip, goal, d = pour_lip(tool, tgt)
            axis = np.cross([0.0, 0.0, 1.0], d)  # z × d: tips the opening toward d
            path = np.zeros((T, 3))
            path[1:-2] = [0.0, 0.0, goal[2] - lip[2]]
            for t, frac in ((T - 2, 0.3), (T - 1, 1.0)):
                rot[t] = Rotation.from_rotvec(axis * angle * frac).as_matrix()
                path[t] = goal + rot[t] @ (ct - lip) - ct  # points p → goal + R (p − lip)
            return path, still, rot
        if q.op == "grasp":
            return still, still, rot
        raise ValueError(f"the keypoint baseline has no keypoints for op `{q.op}`")

    def predict(self, query: FlowQuery, seed: int = 0) -> np.ndarray:
        tool_path, tgt_path, rot = self.plan(query)  # (T, 3), (T, 3), (T, 3, 3)
        ct = query.tool.mean(0)
        rel = query.tool - ct  # rotate the tool set about its own centroid
        n = len(tool_path)  # the horizon's frames (door arcs: one per ARC_STEP_RAD)
        tool = np.stack([ct + tool_path[t] + rel @ rot[t].T for t in range(n)], axis=1)
        target = query.target[:, None, :] + tgt_path[None]
        if query.op in ("open", "close"):  # the held door turns rigidly with the hand (about ct)
            target = np.stack([ct + tool_path[t] + (query.target - ct) @ rot[t].T for t in range(n)], axis=1)
        return np.concatenate([tool, target], axis=0).astype(np.float32)  # (Nq, T, 3)
