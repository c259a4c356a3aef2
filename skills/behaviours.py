"""py-trees behaviours of the affordance policy: seeing (ground, survey), predicting and verifying the flow.

Each behaviour is non-blocking: `initialise` starts (sends a motion target, takes an observation),
`update` polls and returns RUNNING / SUCCESS / FAILURE, `terminate` cancels (holds the arm). A step's
behaviours share its `StepState` (skills/state.py); the run-wide `/held` (the object id in the gripper)
and `/held_model` (its points in the TCP frame) are blackboard keys, declared per behaviour. Following
the flow and the closed loop around it are in skills/closed_loop.py.
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np
import py_trees
from py_trees.common import Access, Status

from bridgeact.flow.base import SCENE_RADIUS_M, FlowQuery
from bridgeact.grounding.base import GroundingError, Region
from bridgeact.skills.context import SkillContext
from bridgeact.skills.state import StepState
from bridgeact.spec import Step

if TYPE_CHECKING:  # type hints only
    from bridgeact.skills.plugin import FlowOp


class StepBehaviour(py_trees.behaviour.Behaviour):
    """Base: the context, the step's state and a blackboard client for the run-wide keys it declares.

    A behaviour that moves the arm (`moves_arm`) holds it when interrupted while RUNNING; resetting one
    that already finished (a memory Selector clearing the failed branch before a recovery) leaves the
    recovery's motion alone. `reporter`: the name its events and failures are reported under (the
    closed loop's nodes report as the loop, so a result's events read "Execute flow: grasp lost").
    """

    moves_arm = False
    decides_branch = False  # a FAILURE that only picks the next branch, not the step's failure reason

    def __init__(self, name: str, ctx: SkillContext, state: StepState, reads: tuple[str, ...] = (),
                 writes: tuple[str, ...] = (), reporter: str | None = None) -> None:
        super().__init__(name=name)
        self.ctx, self.state, self.step = ctx, state, state.index
        self.reporter = reporter or name
        self.bb = self.attach_blackboard_client(name=f"{name}@{state.index}")
        for k in reads:
            self.bb.register_key(key=k, access=Access.READ)
        for k in writes:
            self.bb.register_key(key=k, access=Access.WRITE)

    def get(self, k: str, default=None):
        try:
            return self.bb.get(k)
        except KeyError:
            return default

    def put(self, k: str, v) -> None:
        self.bb.set(k, v, overwrite=True)

    def terminate(self, new_status: Status) -> None:
        if self.moves_arm and new_status == Status.INVALID and self.status == Status.RUNNING:
            self.ctx.robot.hold()

    def fail(self, reason: str) -> Status:
        self.feedback_message = reason
        self.ctx.event(self.step, f"{self.reporter}: {reason}", "WARN")
        return Status.FAILURE


def ground_name(role: str, object_id: str, part: str | None) -> str:
    return f"Ground {role}: {object_id}" + (f"/{part}" if part else "")


class Ground(StepBehaviour):
    """Observe and ground one object (optionally a part) → the step's `<role>_region` and `obs`, checked
    by the grounding verifier (`grounding.verify`): a failed check looks again once (the next tick),
    then the step fails with the verdict's reason. An object not found that was seen before (and is not
    in the hand) is taken from memory, as a recovery. The object in the hand, whose model the hand
    holds, is not checked: the skills take its points from that model (`/held_model`)."""

    def __init__(self, ctx: SkillContext, state: StepState, role: str, object_id: str, part: str | None = None,
                 name: str | None = None, reporter: str | None = None) -> None:
        if role not in ("tool", "target"):
            raise ValueError(f"`role` must be 'tool' or 'target', got {role!r}")
        super().__init__(name or ground_name(role, object_id, part), ctx, state, reads=("/held", "/held_model"),
                         reporter=reporter)
        self.role, self.object_id, self.part = role, object_id, part
        self.looked = 0

    def initialise(self) -> None:
        self.looked = 0

    def update(self) -> Status:
        from bridgeact.grounding.verify import ground_verified

        obs = self.ctx.robot.observe()
        text = self.ctx.text(self.object_id)
        region, verdict = ground_verified(self.ctx.grounder, obs, self.object_id, text, self.part,
                                          self.ctx.objects[self.object_id].type)
        model = self.get("/held_model")
        if model is not None and model[0] == self.object_id == self.get("/held") and self.part is None:
            if region is None or verdict.reason == "ambiguous":  # hidden by the hand, or like another one
                region = held_region(model, self.object_id, self.ctx.robot.tcp(), obs.depth.shape)
            verdict.ok = True  # in the hand: the hand's model of it is what the skills use
        if not verdict.ok:
            remembered = self.ctx.memory.get((self.object_id, self.part))
            if verdict.reason == "not_found" and remembered is not None and self.get("/held") != self.object_id:
                region, t_seen = remembered  # (a held object moves: not from memory)
                self.ctx.recover(self.step, f"{verdict.message}; using its region seen at {t_seen:.1f} s")
            elif self.looked == 0:
                self.looked = 1
                self.ctx.event(self.step, f"{self.name}: `{text}` {verdict.reason}: {verdict.message}; looking again",
                               "WARN")
                return Status.RUNNING
            else:
                return self.fail(f"grounding `{text}` failed: {verdict.reason}: {verdict.message}")
        else:
            self.ctx.memory[(self.object_id, self.part)] = (region, self.ctx.robot.sim_time)
        if region.recovered:
            self.ctx.recover(self.step, f"grounding `{self.part}` failed; fell back to the whole object")
        if self.role == "tool":
            self.state.tool_region = region
        else:
            self.state.target_region = region
        self.state.obs = obs
        if self.ctx.tracer is not None:
            self.ctx.tracer.log_points(f"/world/regions/step{self.step}_{self.role}", region.points)
        self.feedback_message = f"{len(region.points)} points"
        return Status.SUCCESS


class Reground(Ground):
    """Ground again before a re-prediction (inside the closed loop). A failure is reported twice, as the
    grounding's own and as the loop's ("re-grounding failed: …"), the loop's being the step's reason."""

    def __init__(self, ctx: SkillContext, state: StepState, role: str, object_id: str, part: str | None,
                 reporter: str) -> None:
        super().__init__(ctx, state, role, object_id, part, name="Re-g" + ground_name(role, object_id, part)[1:],
                         reporter=reporter)

    def fail(self, reason: str) -> Status:
        self.ctx.event(self.step, f"{ground_name(self.role, self.object_id, self.part)}: {reason}", "WARN")
        return super().fail(f"re-grounding failed: {reason}")


class Survey(py_trees.behaviour.Behaviour):
    """Before anything moves, ground every object the plan names once (fills ctx.memory)."""

    not_a_step = True  # the executor reports per-step results for the plan's steps only

    def __init__(self, ctx: SkillContext, ids: list[str]) -> None:
        super().__init__("Survey the scene")
        self.ctx, self.ids = ctx, ids

    def update(self) -> Status:
        obs = self.ctx.robot.observe()
        seen = 0
        for oid in self.ids:
            try:
                region = self.ctx.grounder.ground(obs, oid, self.ctx.text(oid))
            except GroundingError:
                continue
            self.ctx.memory[(oid, None)] = (region, self.ctx.robot.sim_time)
            seen += 1
        self.feedback_message = f"{seen}/{len(self.ids)} objects seen"
        return Status.SUCCESS


def held_points(T_world_ee: np.ndarray, pts_ee: np.ndarray) -> np.ndarray:
    """Held-object model points (N, 3) in the TCP frame → world, at the hand pose T_world_ee."""
    return (pts_ee @ T_world_ee[:3, :3].T + T_world_ee[:3, 3]).astype(np.float32)


def held_region(model: tuple, object_id: str, T_world_ee: np.ndarray, image_hw: tuple[int, int]) -> Region:
    """The held object's region from the hand's model (`/held_model`) at the hand pose T_world_ee: where it
    is without looking (an empty image mask, grey colours)."""
    pts = held_points(T_world_ee, model[1])
    return Region(object_id, None, pts, np.full_like(pts, 0.5), np.zeros(image_hw, bool), info={"held_model": True})


def held_model_points(model: tuple | None, object_id: str, T_world_ee: np.ndarray) -> np.ndarray | None:
    """The `/held_model` (object id, (N, 3) points in the TCP frame) stored at grasp time → its world
    points at the hand pose T_world_ee, or None when the hand holds no model of `object_id`."""
    if model is None or model[0] != object_id:
        return None
    return held_points(T_world_ee, model[1])


def seen_tool_and_target(ctx: SkillContext, state: StepState, step: Step):
    """The camera-only inputs of a tool op's aim: (T_world_ee → the held tool's points (N, 3) with the hand
    there — the grasp-time model — or None, () → the target's points (M, 3) recorded at the step's start)."""
    def tool(T: np.ndarray) -> np.ndarray | None:
        return held_model_points(ctx.read("/held_model"), step.tool, T)

    def target() -> np.ndarray | None:
        return state.target_points

    return tool, target


def held_or_seen_tool(ctx: SkillContext, state: StepState, step: Step) -> Callable[[np.ndarray], np.ndarray | None]:
    """T_world_ee → the held tool's points (N, 3) with the hand there: the grasp-time model, else its
    region as last seen (at the prediction's start, `T_flow0`) moved rigidly with the hand; None when
    neither is known."""
    model_at = seen_tool_and_target(ctx, state, step)[0]

    def tool_at(T: np.ndarray) -> np.ndarray | None:
        pts = model_at(T)
        if pts is not None or state.tool_region is None or state.T_flow0 is None:
            return pts
        M = T @ np.linalg.inv(state.T_flow0)  # T_flow0 → T, world frame
        return state.tool_region.points @ M[:3, :3].T + M[:3, 3]
    return tool_at


def observe_region(ctx: SkillContext, oid: str) -> Region:
    """A fresh observation's region of `oid` (GroundingError when not seen): what a post-condition judges."""
    return ctx.grounder.ground(ctx.robot.observe(), oid, ctx.text(oid))


def observe_region_near(ctx: SkillContext, oid: str, centre_xy: np.ndarray, radius_m: float) -> Region:
    """A fresh observation's region of `oid` among what is seen within `radius_m` of `centre_xy` (2,,
    world) only — where the robot put it: a lookalike elsewhere cannot answer for it (GroundingError
    when it is not seen there)."""
    from dataclasses import replace

    obs = ctx.robot.observe()
    valid = np.isfinite(obs.depth) & (obs.depth > 0)
    pts, _ = obs.points(valid)  # (N, 3) world, one per valid pixel in row-major order
    far = np.linalg.norm(pts[:, :2] - np.asarray(centre_xy)[:2], axis=1) > radius_m
    depth = obs.depth.copy()
    depth.ravel()[np.flatnonzero(valid.ravel())[far]] = np.nan
    return ctx.grounder.ground(replace(obs, depth=depth, derived_from=obs), oid, ctx.text(oid))


def sample_queries(tool_pts: np.ndarray, target_pts: np.ndarray, n_queries: int,
                   rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The flow's queries: n_queries drawn tool:target = 3:1 from the two point sets (with replacement
    from sets smaller than that) → tool (Nt, 3), target (Ng, 3)."""
    nt = n_queries * 3 // 4
    ng = n_queries - nt
    tq = tool_pts[rng.choice(len(tool_pts), nt, replace=len(tool_pts) < nt)]
    gq = target_pts[rng.choice(len(target_pts), ng, replace=len(target_pts) < ng)]
    return tq, gq


def interaction_scene(obs, robot, tq: np.ndarray, gq: np.ndarray, n_points: int, seed: int) -> np.ndarray:
    """The training scenes' kind of cloud (n_points, 6): the interaction region around the queries, the
    robot's own pixels replaced by its finger pads."""
    return obs.scene_cloud(n_points, seed=seed, centre=np.concatenate([tq, gq]).mean(0), radius_m=SCENE_RADIUS_M,
                           exclude_self=True, extra=robot.gripper_points(64))


def moving_rows(plugin: "FlowOp", nt: int, ng: int) -> np.ndarray:
    """Rows of the flow (Nq,) that move rigidly with the hand (tool rows first)."""
    rows = np.zeros(nt + ng, bool)
    rows[:nt] = True  # tool: the gripper (single-object ops) or the held object (o2o)
    if plugin.spec.kind == "single" and plugin.spec.holds == "target":
        rows[nt:] = True  # the held target moves with the gripper
    return rows


class PredictFlow(StepBehaviour):
    """Queries (tool:target = 3:1) + scene cloud → flow (Nq, T, 3) → the step's `flow`.

    `mode`: "predict" (the step's first prediction: it starts this run of the step, `run_t0`),
    "resample" (a rejected first prediction drawn again, seed offset 1) or "re-predict" (the closed
    loop's k-th re-prediction, seed offset 10 k, reported as the loop).
    """

    OFFSETS = {"predict": lambda s: 0, "resample": lambda s: 1, "re-predict": lambda s: 10 * s.replans}
    NAMES = {"predict": "Predict flow", "resample": "Resample flow", "re-predict": "Re-predict flow"}

    def __init__(self, ctx: SkillContext, state: StepState, plugin: "FlowOp", step: Step, mode: str = "predict",
                 n_queries: int = 128, reporter: str | None = None) -> None:
        if mode not in self.OFFSETS:
            raise ValueError(f"`mode` must be one of {', '.join(self.OFFSETS)}, got {mode!r}")
        super().__init__(self.NAMES[mode], ctx, state, reads=("/held_model",), reporter=reporter)
        self.plugin, self.op, self.params, self.mode, self.nq = plugin, step.op, step.params, mode, n_queries
        self.text = plugin.instruction(ctx, step)
        self.step_def = step

    def predict(self) -> Status:
        ctx, st = self.ctx, self.state
        seed_offset = self.OFFSETS[self.mode](st)
        rng = np.random.default_rng(ctx.seed + 1000 * self.step + seed_offset)
        target: Region = st.target_region
        tool_region = st.tool_region
        tool_pts = tool_region.points if (tool_region is not None and self.plugin.spec.kind == "o2o") \
            else ctx.robot.gripper_points(self.nq * 3 // 4)
        if tool_region is not None:  # the whole held object as stored at grasp time, blade included
            model_pts = held_model_points(self.get("/held_model"), tool_region.object_id, ctx.robot.tcp())
            tool_pts = tool_pts if model_pts is None else model_pts
        tq, gq = sample_queries(tool_pts, target.points, self.nq, rng)
        scene = interaction_scene(st.obs, ctx.robot, tq, gq, ctx.n_scene_points, ctx.seed + self.step)
        context = {"target_points": target.points}  # the whole grounded region (door geometry)
        context.update(self.plugin.flow_context(ctx, st, self.step_def, target, tool_pts))
        q = FlowQuery(scene=scene, tool=tq, target=gq, text=self.text, op=self.op, params=self.params,
                      context=context)
        st.flow = ctx.flow.predict(q, seed=ctx.seed + 7 * self.step + seed_offset)
        st.flow_rows = moving_rows(self.plugin, len(tq), len(gq))
        st.T_flow0 = ctx.robot.tcp()
        if ctx.tracer is not None:
            ctx.tracer.log_flow(f"/world/flow/step{self.step}", st.flow)
        self.feedback_message = f"prediction {st.predictions}" if self.mode == "re-predict" else ""
        return Status.SUCCESS

    def initialise(self) -> None:
        if self.mode == "resample":  # the recovery: the first prediction was rejected
            self.ctx.recover(self.step, f"flow rejected ({self.state.flow_rejected}); resampled")
        if self.mode != "predict":
            return
        self.state.run_t0 = self.ctx.robot.sim_time  # this run of the step (a retry re-estimates the door)
        if hasattr(self.ctx.flow, "spec_for"):  # a predictor per op: say which one answers this step
            self.ctx.event(self.step, f"flow predictor for {self.op}: {Path(self.ctx.flow.spec_for(self.op)).name}")

    def update(self) -> Status:
        if self.mode == "re-predict":  # inside the closed loop: any error ends the step with its waypoint
            try:
                return self.predict()
            except Exception as e:  # noqa: BLE001 - reported as the loop's failure
                return self.fail(f"waypoint {self.state.waypoint + 1}: {e}")
        try:
            return self.predict()
        except (ValueError, GroundingError) as e:
            return self.fail(f"flow prediction failed: {e}")


def flow_sanity(flow: np.ndarray, rows: np.ndarray, plugin: "FlowOp | None" = None,
                table_z: float = -0.005) -> str | None:
    """None if the flow is plausible (and, with `plugin`, for its op: `FlowOp.flow_check`), else the reason."""
    if not np.all(np.isfinite(flow)):
        return "flow has non-finite values"
    disp = np.linalg.norm(flow[rows, -1] - flow[rows, 0], axis=1)
    if float(np.median(disp)) > 0.6:
        return f"flow moves {np.median(disp):.2f} m in one horizon (> 0.6 m)"
    if float(flow[rows, :, 2].min()) < table_z - 0.01:
        return "flow moves the manipulated points into the table"
    return None if plugin is None else plugin.flow_check(flow, rows)


class VerifyFlow(StepBehaviour):
    """Flow sanity (magnitude, no motion into the table, the op's own check). The first check only
    decides whether to resample (`decides_branch`); the check of the resampled flow fails the step."""

    def __init__(self, ctx: SkillContext, state: StepState, plugin: "FlowOp", resampled: bool = False) -> None:
        super().__init__("Verify resampled flow" if resampled else "Verify flow", ctx, state, reporter="Verify flow")
        self.plugin, self.resampled = plugin, resampled
        self.decides_branch = not resampled

    def update(self) -> Status:
        reason = flow_sanity(self.state.flow, self.state.flow_rows, self.plugin)
        if reason is None:
            return Status.SUCCESS
        if self.resampled:
            return self.fail(f"flow rejected twice: {reason}")
        self.state.flow_rejected = reason
        self.feedback_message = f"flow rejected ({reason})"
        return Status.FAILURE


def verify_with_resample(ctx: SkillContext, state: StepState, plugin: "FlowOp", step: Step) -> py_trees.behaviour.Behaviour:
    """Selector[Verify flow, Sequence[Resample flow, Verify resampled flow]]: one resample of a rejected flow."""
    again = py_trees.composites.Sequence(name="Resample once", memory=True, children=[
        PredictFlow(ctx, state, plugin, step, "resample"), VerifyFlow(ctx, state, plugin, resampled=True)])
    return py_trees.composites.Selector(name="Verify flow (resample once)", memory=True,
                                        children=[VerifyFlow(ctx, state, plugin), again])
