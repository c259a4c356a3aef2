"""The Python API: what `bridgeact run` and `bridgeact plan` do, for your own code (docs/api.md).

    import bridgeact
    result = bridgeact.run_scenario("pickup_cup", seed=1, flow="keypoint", grounder="oracle")
    result.success          # True / False
    result.to_json()        # the result JSON of `bridgeact run --json`
    bridgeact.plan("put the cup on the plate", "place_cup_on_plate").steps
    scenes = bridgeact.generate("pour", count=3, seed=0, split="train", out="gen/")  # the scene generator

A scenario is a path to a scenario YAML or the name of a shipped one (`bridgeact.scenarios.names()`).
Bad input raises ValueError (a scenario error, a bad option or planner name) or
`bridgeact.agent.plan.PlanRefusal` (an instruction the planner refuses); nothing exits the process.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

from bridgeact.spec import ObjectSpec, Scenario, Step

__all__ = ["GeneratedScene", "PlanResult", "RunResult", "generate", "plan", "run_scenario"]



@dataclass(frozen=True)
class RunResult:
    """One run's result; `data` is the result JSON's content (docs/contracts.md §4)."""

    data: dict[str, Any]

    @property
    def success(self) -> bool:
        return bool(self.data["success"])

    @property
    def failure(self) -> dict[str, Any] | None:
        """{step, op, reason, recoveries_tried} when the run failed, else None."""
        return self.data["failure"]

    def to_dict(self) -> dict[str, Any]:
        return json.loads(json.dumps(self.data))  # a deep copy, as JSON types

    def to_json(self, indent: int | None = 2) -> str:
        """The result JSON, as `bridgeact run --json OUT.json` writes it."""
        return json.dumps(self.data, indent=indent) + "\n"


@dataclass(frozen=True)
class PlanResult:
    """A canonical, validated plan for an instruction (`bridgeact plan`)."""

    instruction: str
    steps: list[Step] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        from bridgeact.agent.plan import plan_to_dict

        return plan_to_dict(self.steps, self.instruction)

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent)


def _scenario(scene: str | Path | Scenario, seed: int | None = None) -> Scenario:
    """A loaded scenario (ScenarioError, a ValueError, when it cannot be used)."""
    if isinstance(scene, Scenario):
        return scene
    from bridgeact.runtime.scenario import load_scenario
    from bridgeact.scenarios import find

    return load_scenario(find(scene), seed=seed)


def _run_config(options: dict[str, Any], params: dict[str, dict[str, Any]] | None,
                config: str | None) -> tuple[Any, list[str]]:
    """(the checked run configuration `bridgeact run` resolves from the same flags (runtime/run_config.py),
    those flags); a bad option raises ValueError with the command line's message."""
    import contextlib
    import io

    from bridgeact.runtime.cli import BadInput, build_parser
    from bridgeact.runtime.cli_commands import resolve_config

    argv = ["run", "-"]
    for key, value in options.items():
        if value is not None:
            argv += [f"--{key}", str(value)]
    for op, values in (params or {}).items():
        argv += [f"--param={op}.{name}={value}" for name, value in values.items()]
    if config:
        argv += ["--config", str(config)]
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            args = build_parser().parse_args(argv)
        return resolve_config(args), argv[2:]
    except SystemExit:
        raise ValueError(err.getvalue().strip().splitlines()[-1]) from None
    except BadInput as e:
        raise ValueError(str(e)) from None


def run_scenario(path: str | Path | Scenario, seed: int | None = None, *, planner: str | None = None,
                 policy: str | None = None, grounder: str | None = None, flow: str | None = None,
                 embodiment: str | None = None, renderer: str | None = None, rerun: str | None = None,
                 params: dict[str, dict[str, Any]] | None = None, instruction: str | None = None,
                 config: str | None = None) -> RunResult:
    """Run one scenario as `bridgeact run` does: the same defaults (an option left None), the same checks,
    the same result JSON.

    `seed`: the scenario's own when None. `planner` plans the scenario's instruction when it has no
    `steps:` (or `instruction`, which overrides it, as `bridgeact do`). `params`: step parameters by op,
    {"cut": {"aim": "flow"}} (as `--param cut.aim=flow`). `rerun`: a path for a Rerun recording.
    `config`: a run-configuration YAML (as `--config`; the options given here win over it).
    """
    from bridgeact.runtime.cli import BadInput
    from bridgeact.runtime.cli_commands import _params, _record, resolve_steps
    from bridgeact.runtime.executor import RunOptions, run_steps

    cfg, flags = _run_config({"seed": seed, "planner": planner, "policy": policy, "grounder": grounder, "flow": flow,
                       "embodiment": embodiment, "renderer": renderer}, params, config)
    scn = _scenario(path, cfg.seed)
    run_seed = scn.seed if cfg.seed is None else cfg.seed
    try:
        steps = resolve_steps(scn, cfg.planner, instruction)
    except BadInput as e:
        raise ValueError(str(e)) from None
    opts = RunOptions(seed=run_seed, policy=cfg.policy, grounder=cfg.grounder, flow=cfg.flow.spec(), rerun=rerun,
                      renderer=cfg.renderer, embodiment=cfg.embodiment, params=_params(cfg.param_texts()))
    result = _record(run_steps(scn, steps, opts), cfg, run_seed)
    result["provenance"]["argv"] = ["run", str(getattr(path, "path", path)), *flags]  # the same run's command line
    return RunResult(result)


def plan(instruction: str, scene: str | Path | Scenario | Sequence[ObjectSpec], planner: str | None = None) -> PlanResult:
    """The plan `bridgeact plan INSTRUCTION --scene SCENE` prints. `scene`: a scenario (path, shipped name or
    loaded) or its objects. Raises PlanRefusal when the planner refuses (`.reason` says why)."""
    from bridgeact.agent.api import DEFAULT_PLANNER, plan_instruction

    if isinstance(scene, (str, Path, Scenario)):
        objects = _scenario(scene).objects
    else:
        objects = list(scene)
    return PlanResult(instruction, plan_instruction(instruction, objects, planner or DEFAULT_PLANNER))


@dataclass(frozen=True)
class GeneratedScene:
    """One generated scenario (`bridgeact generate`): its file name, the YAML text, and the steps the
    generator's reach check followed (for `multi`, the plan the planner should find)."""

    name: str  # <op>_<split>_s<seed>_<index>
    yaml: str
    plan: list[dict[str, Any]]

    def load(self) -> Scenario:
        """The scenario, loaded as `bridgeact run` loads a file."""
        from bridgeact.runtime.scenario import load_scenario_text

        return load_scenario_text(self.yaml, f"{self.name}.yaml")


def generate(ops: str | Sequence[str] = "all", count: int = 1, seed: int = 0, split: str = "train",
             out: str | Path | None = None) -> list[GeneratedScene]:
    """`count` scenes per op of `ops` ("all", "multi", an op name, a comma list or a list of names) on the
    `train` or `test` split, deterministic in `seed` (docs/generator.md); with `out`, also written there
    as `bridgeact generate --out` writes them (all or nothing). Bad arguments raise ValueError."""
    from bridgeact.runtime.generate import ranges
    from bridgeact.runtime.generate.generator import GROUPS, generate as _generate, parse_ops
    from bridgeact.runtime.generate.writer import WriteError, write_all

    try:
        groups = parse_ops(ops if isinstance(ops, str) else ",".join(ops))
    except ValueError as e:
        raise ValueError(f"`ops` {e}: write all, multi, or a comma list of: {', '.join(GROUPS)}") from None
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise ValueError(f"`count` must be an int ≥ 1, got {count!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"`seed` must be an int ≥ 0, got {seed!r}")
    if split not in ranges.SPLITS:
        raise ValueError(f"`split` must be one of {', '.join(ranges.SPLITS)}, got {split!r}")
    files = _generate(groups, count, seed, split)
    if out is not None:
        try:
            write_all([(g.file, g.text) for g in files], out)
        except WriteError as e:
            raise ValueError(f"`out`: {e}") from None
    return [GeneratedScene(g.file.removesuffix(".yaml"), g.text, g.plan) for g in files]
