"""Behaviour-tree executor on simulated time.

Ticks the tree at a fixed rate (default 20 Hz) while physics runs at 240 Hz
between ticks. The whole plan is wrapped in a sim-time timeout from the
scenario's `limits.time_s`. The result JSON (docs/contracts.md §4) is produced also
when a step fails, an exception escapes a behaviour, or the run is
interrupted. Stop signals are taken between ticks (`STOP`): while the tree runs, SIGINT
(and SIGTERM, when the caller asks for it) only sets a flag that the loop reads before the
next tick (a KeyboardInterrupt raised at an arbitrary point can land in a finaliser, which
Python reports and swallows, and the run goes on); a second Ctrl-C interrupts at once —
except while the results are being written (`STOP.protect()`: the trace closed, the JSON
written), which a second signal never cuts short. Progress is logged (`logging`, one line
when a step starts and when it ends).
"""
from __future__ import annotations

import logging
import signal
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator

import py_trees
from py_trees.common import Status

from bridgeact.spec import RUN_DEFAULTS, Scenario, Step


@dataclass
class RunOptions:
    seed: int = 0
    policy: str = RUN_DEFAULTS["policy"]
    grounder: str = RUN_DEFAULTS["grounder"]
    flow: str = RUN_DEFAULTS["flow"]  # the shipped learned flow (docs/contracts.md §3); "keypoint" is the baseline
    tick_hz: float = 20.0
    rerun: str | None = None
    renderer: str = RUN_DEFAULTS["renderer"]
    camera_every_ticks: int = 10
    embodiment: str = RUN_DEFAULTS["embodiment"]  # scripted policy: "franka" or "hand"
    show_tree: bool = False  # print the behaviour tree before running (`bridgeact do`)
    announce: bool = False  # one stderr line when ticking starts (the CLI sets it)
    # Called after every tick with (world, tick): recorders, fault injection. Privileged.
    on_tick: Callable[[Any, int], None] | None = None
    # {op: {name: value}}: set on every step of that op (`--param OP.NAME=VALUE`, checked by the CLI)
    params: dict[str, dict[str, Any]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not 1.0 <= self.tick_hz <= 240.0:
            raise ValueError(f"`tick_hz` must be in [1, 240], got {self.tick_hz}")
        if self.seed < 0:
            raise ValueError(f"`seed` must be ≥ 0, got {self.seed}")



class _CtrlC:
    """Stop signals between ticks (module note). `requested` is the first signal's name ("SIGINT",
    "SIGTERM") or None; a second SIGINT raises KeyboardInterrupt unless inside `protect()`. `install` nests:
    the outermost call installs the handlers (main thread only), the matching `restore` puts the previous
    ones back."""

    def __init__(self) -> None:
        self.requested: str | None = None
        self._previous: dict[int, Any] = {}
        self._depth = 0
        self._protected = 0

    def install(self, sigterm: bool = False) -> None:
        if threading.current_thread() is not threading.main_thread():
            return
        if self._depth == 0:
            self.requested = None
            self._previous[signal.SIGINT] = signal.signal(signal.SIGINT, self._on_signal)
        if sigterm and signal.SIGTERM not in self._previous:
            self._previous[signal.SIGTERM] = signal.signal(signal.SIGTERM, self._on_signal)
        self._depth += 1

    def restore(self) -> None:
        if self._depth == 0:
            return
        self._depth -= 1
        if self._depth == 0:
            for sig, prev in self._previous.items():
                signal.signal(sig, prev)
            self._previous.clear()

    @contextmanager
    def protect(self) -> Iterator[None]:
        """A section a second signal does not interrupt (writing the results)."""
        self._protected += 1
        try:
            yield
        finally:
            self._protected -= 1

    def _on_signal(self, signum: int, frame: Any) -> None:  # no I/O here: a handler may interrupt a write
        if self.requested is None:
            self.requested = signal.Signals(signum).name
            return
        if signum == signal.SIGINT and not self._protected:
            raise KeyboardInterrupt


STOP = _CtrlC()  # the process's stop signals: the CLI installs it for a whole command, run_steps for a run
log = logging.getLogger(__name__)
INTERRUPTED = {"SIGINT": "interrupted by the user (Ctrl-C)", "SIGTERM": "terminated (SIGTERM)"}


def _step_nodes(root: py_trees.composites.Sequence) -> list[py_trees.behaviour.Behaviour]:
    plan = root.children[0] if isinstance(root, py_trees.decorators.Decorator) else root
    return [c for c in plan.children if not getattr(c, "not_a_step", False)]  # skip e.g. the survey


def _failure_reason(node: py_trees.behaviour.Behaviour) -> str:
    """Deepest FAILURE leaf's feedback message (a leaf whose FAILURE only chose a branch — a check before a
    resample or a re-plan, `decides_branch` — is not the reason)."""
    for child in node.iterate():
        if child is not node and child.status == Status.FAILURE and not list(getattr(child, "children", [])) \
                and not getattr(child, "decides_branch", False):
            return child.feedback_message or f"{child.name} failed"
    return node.feedback_message or f"{node.name} failed"


def runtime_flow(name: str) -> Any:
    """The run's flow predictor; a torch model predicts on one intra-op thread, so its predictions (and
    the run) do not depend on the machine's core count or `regress --jobs`."""
    from bridgeact.flow.base import make_flow

    flow = make_flow(name)
    if getattr(flow, "num_threads", 0) is None:
        flow.num_threads = 1
    return flow


@dataclass
class _Run:
    """One run's pieces, built by `_setup` (see run_steps)."""

    world: Any
    tracer: Any
    injector: Any
    robot: Any
    ctx: Any
    root: Any
    nodes: list[Any]
    steps: list[Step]
    started: dict[int, float] = field(default_factory=dict)
    ended: dict[int, float] = field(default_factory=dict)
    final: dict[int, str] = field(default_factory=dict)  # status when each step ended (a later stop() resets nodes)


def _skeleton(scn: Scenario, steps: list[Step], opts: RunOptions) -> dict[str, Any]:
    result: dict[str, Any] = {"scenario": scn.name, "seed": opts.seed, "success": False, "failure": None,
                              "plan": {"steps": [s.to_dict() for s in steps]}, "steps": [],
                              "predicates": [], "sim_time_s": 0.0, "wall_time_s": 0.0,
                              "options": {"policy": opts.policy, "grounder": opts.grounder, "flow": opts.flow}}
    if opts.params:
        from bridgeact.agent.plan import format_param_overrides

        result["options"]["params"] = format_param_overrides(opts.params)
    return result


def _setup(scn: Scenario, steps: list[Step], opts: RunOptions, opened: list[Any]) -> _Run:
    """World, tracer, skill context and tree; what needs closing is appended to `opened` as it opens."""
    from bridgeact.grounding.base import make_grounder
    from bridgeact.runtime.faults import FaultInjector
    from bridgeact.runtime.interface import RobotInterface, Segmentation
    from bridgeact.runtime.policies import get_policy, is_privileged
    from bridgeact.runtime.scenario import apply_randomization
    from bridgeact.runtime.trace import Tracer
    from bridgeact.runtime.world import World
    from bridgeact.skills.context import SimTimeout, SkillContext
    from bridgeact.spec import role_phrases

    build_tree = get_policy(opts.policy)
    world_scn = apply_randomization(scn, opts.seed)
    py_trees.blackboard.Blackboard.clear()
    world = World(world_scn, seed=opts.seed, renderer=opts.renderer)
    opened.append(world)
    tracer = Tracer(opts.rerun, run_name=scn.name, camera_every_ticks=opts.camera_every_ticks)
    opened.append(tracer)
    injector = FaultInjector(scn.faults, opts.seed) if scn.faults else None
    segmentation = Segmentation()
    robot = RobotInterface(world, injector, segmentation)
    grounder = make_grounder(opts.grounder)
    if getattr(grounder, "privileged", False):  # the oracle: the frames' segmentation through its own channel, not the observation
        grounder.segmentation = segmentation
    # The policy is told each object's id, type and colour word (SceneObject) and the plan; the simulator
    # itself only if it is a privileged policy (docs/runtime.md, "What the policy sees").
    ctx = SkillContext(robot=robot, grounder=grounder, flow=runtime_flow(opts.flow),
                       objects={o.id: o.scene_object() for o in world_scn.objects}, seed=opts.seed, tracer=tracer,
                       phrases=role_phrases(steps))
    plan = build_tree(ctx, steps, world if is_privileged(opts.policy) else None, embodiment=opts.embodiment)
    root = SimTimeout("task", plan, scn.time_s, clock=lambda: world.sim_time)
    return _Run(world, tracer, injector, robot, ctx, root, _step_nodes(root), steps)


def _label(s: Step) -> str:
    return f"{s.op} {s.target}" + (f" with {s.tool}" if s.tool else "")


def _tick_loop(run: _Run, opts: RunOptions, say: Callable[..., None]) -> None:
    """Tick until the tree stops; a stop signal raises KeyboardInterrupt between ticks."""
    world, tracer, robot, root, nodes = run.world, run.tracer, run.robot, run.root, run.nodes
    substeps = max(1, int(round(240.0 / opts.tick_hz)))
    tick, wall0 = 0, time.perf_counter()
    while True:
        if STOP.requested:
            raise KeyboardInterrupt
        tracer.set_time(tick, world.sim_time)
        root.tick_once()
        for i, n in enumerate(nodes):
            if n.status != Status.INVALID and i not in run.started:
                run.started[i] = world.sim_time
                say("step %d/%d %s: started at %.1f s sim", i + 1, len(nodes), _label(run.steps[i]), world.sim_time)
            if n.status in (Status.SUCCESS, Status.FAILURE) and i not in run.ended:
                run.ended[i] = world.sim_time
                run.final[i] = n.status.name
                say("step %d/%d %s: %s after %.1f s sim (%.1f s wall so far)", i + 1, len(nodes),
                    _label(run.steps[i]), n.status.name, world.sim_time - run.started.get(i, 0.0),
                    time.perf_counter() - wall0)
        tracer.log_tree(root)
        if tracer.enabled:
            tracer.log_tcp(robot.tcp(), robot.gripper_width())
            tracer.log_object_poses(world.object_poses())
            if tick % opts.camera_every_ticks == 0:
                obs = robot.last_obs if robot.last_obs is not None else robot.observe()
                tracer.log_camera(tick, obs.rgb, obs.depth, obs.K, obs.T_world_cam)
                if tick == 0:
                    cloud = obs.scene_cloud(4096)  # (4096, 6) xyz + rgb
                    tracer.log_points("/world/scene_cloud", cloud[:, :3], cloud[:, 3:])
        if run.injector is not None:
            run.injector.on_tick(world, tick)
        if opts.on_tick is not None:
            opts.on_tick(world, tick)
        if root.status != Status.RUNNING:
            break
        world.step(substeps)
        tick += 1


def _finish(run: _Run, scn: Scenario, result: dict[str, Any], interrupted: str | None, error: str | None) -> None:
    """Step records, failure, predicates and times into `result` (the tree has stopped)."""
    from bridgeact.runtime.predicates import evaluate

    world, root, nodes, ctx, steps = run.world, run.root, run.nodes, run.ctx, run.steps
    root.stop(Status.INVALID) if root.status == Status.RUNNING else None
    world.settle(1.0) if interrupted is None else None
    for i, (s, n) in enumerate(zip(steps, nodes)):
        status = run.final.get(i, "FAILURE" if i in run.started else "NOT_RUN")
        result["steps"].append({"op": s.op, "target": s.target, **({"tool": s.tool} if s.tool else {}),
                                "status": status, "recoveries": len(ctx.recoveries.get(i, [])),
                                "recovery_log": ctx.recoveries.get(i, []),
                                "sim_time_s": round(run.ended.get(i, world.sim_time) - run.started.get(i, 0.0), 3)
                                if i in run.started else 0.0})
    failed = next((i for i, r in enumerate(result["steps"]) if r["status"] in ("FAILURE",)), None)
    if failed is not None or interrupted or error or root.status != Status.SUCCESS:
        i = failed if failed is not None else len(run.started) - 1
        reason = interrupted or error or (_failure_reason(nodes[i]) if i >= 0 else root.feedback_message)
        if root.feedback_message.startswith("timed out"):
            reason = f"{root.feedback_message} (limits.time_s)"
        result["failure"] = {"step": max(i, 0), "op": steps[max(i, 0)].op, "reason": reason,
                             "recoveries_tried": ctx.recoveries.get(max(i, 0), [])}
    result["predicates"] = evaluate(world, scn.success) if interrupted is None else []
    plan_ok = result["failure"] is None
    result["success"] = bool(plan_ok and all(p["holds"] for p in result["predicates"]))
    if plan_ok and not result["success"]:
        bad = [p["predicate"] for p in result["predicates"] if not p["holds"]]
        result["failure"] = {"step": None, "op": None, "reason": f"success predicates do not hold: {', '.join(bad)}",
                             "recoveries_tried": []}
    result["sim_time_s"] = round(world.sim_time, 3)
    result["events"] = ctx.events
    if run.injector is not None:
        result["faults"] = run.injector.log
    if result["failure"] is not None:
        run.tracer.log_event("/events/failure", str(result["failure"]), "ERROR")


def run_steps(scn: Scenario, steps: list[Step], opts: RunOptions) -> dict[str, Any]:
    """Build the world, run the plan, evaluate the predicates → result dict (docs/contracts.md §4). A stop signal
    before the first tick gives a result too (no step run, `interrupted`)."""
    if opts.params:
        from bridgeact.agent.plan import with_params

        steps = with_params(steps, opts.params)
    say = log.info if opts.announce else log.debug
    wall0 = time.perf_counter()
    result = _skeleton(scn, steps, opts)
    opened: list[Any] = []
    interrupted = error = None
    run: _Run | None = None
    STOP.install()
    try:
        try:
            say("setting up %s seed %s: the world, grounder %s, flow %s", scn.name, opts.seed, opts.grounder, opts.flow)
            run = _setup(scn, steps, opts, opened)
            if opts.show_tree:
                say("behaviour tree:\n%s", py_trees.display.unicode_tree(run.root))
            say("running %s seed %s (policy %s, grounder %s, flow %s; %d steps, limit %g s sim)", scn.name, opts.seed,
                opts.policy, opts.grounder, opts.flow, len(steps), scn.time_s)
            _tick_loop(run, opts, say)
        except KeyboardInterrupt:
            interrupted = INTERRUPTED.get(STOP.requested or "SIGINT", INTERRUPTED["SIGINT"])
            log.warning("%s: writing what the run has so far", interrupted)
        except Exception as e:  # noqa: BLE001 - a crashing behaviour still yields a result
            if run is None:
                raise  # the run could not be built: the caller's problem, not the run's
            error = f"{type(e).__name__}: {e}"
        finally:
            with STOP.protect():
                if run is not None:
                    try:
                        _finish(run, scn, result, interrupted, error)
                    except Exception as e:  # noqa: BLE001 - a crash while settling or judging: still a result
                        log.error("%s seed %s: internal error while finishing the run: %s", scn.name, opts.seed, e)
                        result["success"] = False
                        result["failure"] = {**(result.get("failure") or {"step": None, "op": None,
                                                                           "recoveries_tried": []}),
                                             "reason": f"internal error while finishing the run: "
                                                       f"{type(e).__name__}: {str(e)[:300]}"}
                elif interrupted:
                    result["steps"] = [{"op": s.op, "target": s.target, **({"tool": s.tool} if s.tool else {}),
                                        "status": "NOT_RUN", "recoveries": 0, "recovery_log": [], "sim_time_s": 0.0}
                                       for s in steps]
                    result["failure"] = {"step": 0, "op": steps[0].op if steps else None,
                                         "reason": f"{interrupted} before the first tick", "recoveries_tried": []}
                result["wall_time_s"] = round(time.perf_counter() - wall0, 3)
                for thing in reversed(opened):  # tracer, then world
                    thing.close()
    finally:
        STOP.restore()
    if interrupted:
        result["interrupted"] = True
        result["signal"] = STOP.requested or "SIGINT"
    return result
