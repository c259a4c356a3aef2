"""Regression runner: scenario files × seeds → success table + the regress JSON of docs/contracts.md §5.

`compare()` runs several configurations (the base options plus `--also` variants, e.g. `flow=keypoint`,
`policy=scripted`) over the same scenarios and seeds, one task per run on a `bridgeact.parallel`
backend (the local pool, or Ray with `--backend ray`), and `format_comparison` prints them side by side.

What `regress` guarantees around the runs:
- every scenario file is checked before the first run, and every bad one is named (`load_all`); a suite
  list that lists itself, directly or through other lists, is bad input (`collect`);
- an unwritable `--json` path is found before the first run (`check_output`);
- interrupted (Ctrl-C, a second Ctrl-C, SIGTERM), the runs already finished are kept: `compare` returns
  them with `interrupted` set, and `finish` writes them (atomically: a temp file, then `os.replace`)
  and prints their table;
- `--resume` skips the runs already in the `--json` file, keyed by scenario file + seed + configuration;
- the exit code is 0 when every run succeeded, 1 when any failed, 128 + the signal when interrupted
  (130 Ctrl-C, 143 SIGTERM).
"""
from __future__ import annotations

import json
import os
import signal
import tempfile
import threading
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

from bridgeact.runtime.regress_table import CONFIG_KEYS, format_comparison, format_table, label  # noqa: F401
from bridgeact.spec import RUN_DEFAULTS


class SuiteError(ValueError):
    """A suite list that cannot be expanded (it lists itself); str() names the chain and the fix."""


class ResumeError(ValueError):
    """`--resume` of a file that is not a regress report; str() names it and the fix."""


def collect(paths: Sequence[str], _within: tuple[Path, ...] = ()) -> list[Path]:
    """Scenario files from files, folders (their *.yaml) and suite lists (*.txt: one path per line
    relative to the list, `#` comments). A list that includes itself raises SuiteError."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            out += sorted(p.glob("*.yaml"))
        elif p.suffix == ".txt" and p.is_file():
            here = p.resolve()
            if here in _within:
                chain = " → ".join(str(x) for x in (*_within[_within.index(here):], here))
                raise SuiteError(f"suite list {here} includes itself ({chain}); a suite list names scenario "
                                 "files, folders or other lists, never one that includes it: remove the line that closes the loop.")
            for line in p.read_text().splitlines():
                line = line.split("#", 1)[0].strip()
                if line:
                    out += collect([str((p.parent / line).resolve())], (*_within, here))
        else:
            out.append(p)
    return out


def load_all(files: Sequence[Path]) -> tuple[list[Any], list[str]]:
    """(scenarios, errors): every file is read; each bad one adds its one-paragraph error."""
    from bridgeact.runtime.scenario import ScenarioError, load_scenario

    scns, errors = [], []
    for f in files:
        try:
            scns.append(load_scenario(f))
        except ScenarioError as e:
            errors.append(str(e))
    return scns, errors


def parse_variant(text: str, base: dict[str, str]) -> dict[str, str]:
    """`flow=keypoint,policy=scripted` → the base options with those keys replaced; each
    `param=op.name=value` is added to the base's step parameters (the same op.name replaced)."""
    out, last = dict(base), None
    for part in text.split(","):
        key, sep, value = part.partition("=")
        key = key.strip()
        if sep and key == "param" and value.strip():
            name = value.strip().partition("=")[0]
            kept = [q for q in out.get("param", "").split(",") if q and q.partition("=")[0] != name]
            out["param"], last = ",".join(kept + [value.strip()]), key
        elif sep and key in CONFIG_KEYS and value.strip():
            out[key], last = value.strip(), key
        elif last == "flow" and sep:  # a flow option: flow=diffusion:a=1,b=2
            out["flow"] += f",{part.strip()}"
        else:
            raise ValueError(f"--also `{text}`: expected KEY=VALUE[,KEY=VALUE] with KEY one of "
                             f"{', '.join(CONFIG_KEYS)}, e.g. `--also flow=keypoint`")
    return out


def _one(job: tuple) -> dict[str, Any]:
    from bridgeact.runtime.executor import RunOptions, run_steps

    scn, steps, seed, policy, grounder, flow, embodiment, params = job
    return run_steps(scn, steps, RunOptions(seed=seed, policy=policy, grounder=grounder, flow=flow,
                                            embodiment=embodiment, params=params))


def _summarise(results: list[dict[str, Any]], cfg: dict[str, Any], seeds: int, first_seed: int = 0) -> dict[str, Any]:
    summary: dict[str, dict[str, int]] = {}
    for r in results:
        s = summary.setdefault(r["scenario"], {"success": 0, "runs": 0, "recovery_tried": 0, "recovered": 0})
        s["runs"] += 1
        s["success"] += int(r["success"])
        tried = sum(int(st.get("recoveries", 0)) for st in r.get("steps", [])) > 0
        s["recovery_tried"] += int(tried)
        s["recovered"] += int(tried and r["success"])
    return {"results": results, "summary": summary, "options": {**cfg, "seeds": seeds, "first_seed": first_seed}}


def _file_of(scn: Any) -> str:
    """The scenario's file as a resume key: its resolved path (the object itself in tests)."""
    path = getattr(scn, "path", None)
    return str(Path(path).resolve()) if path else str(scn)


def run_key(scenario_file: str, seed: int, cfg: dict[str, Any], planner: str | None) -> tuple:
    """What makes two runs the same run: scenario file, seed, configuration, planner."""
    return (scenario_file, int(seed), *(str(cfg.get(k, "")) for k in CONFIG_KEYS), planner or "")


def previous_runs(path: str | None) -> dict[tuple, dict[str, Any]]:
    """Finished runs of an earlier `regress --json` file by `run_key` ({} when it does not exist yet);
    a file that is not a regress report raises ResumeError naming it."""
    if not path or not Path(path).exists():
        return {}
    try:
        data = json.loads(Path(path).read_text())
        reports = [data] + list(data.get("compare", []))
        out = {}
        for rep in reports:
            cfg, planner = rep["options"], rep["options"].get("planner")
            for r in rep["results"]:
                if "scenario_file" in r and not r.get("interrupted"):
                    out[run_key(r["scenario_file"], r["seed"], cfg, planner)] = r
        return out
    except (ValueError, KeyError, TypeError, AttributeError, OSError) as e:
        raise ResumeError(f"--resume: {path} is not a regress report ({type(e).__name__}: {e}); "
                         "resume from the --json file of an earlier regress, or leave --resume out.") from None


class _Interrupts:
    """While the runs go on and their results are written (main thread only): the first SIGINT or SIGTERM
    raises KeyboardInterrupt, which ends the runs (the finished ones are kept); later ones are ignored,
    so a second Ctrl-C cannot cut short the writing of what finished. (During an in-process run the
    executor's own Ctrl-C handling stands in for this one.)"""

    def __init__(self, exiting: bool = False) -> None:
        self.fired = False
        self.signum = signal.SIGINT  # the first signal's (a run's own Ctrl-C counts as SIGINT)
        self.exiting = exiting  # the process exits right after: once interrupted, keep ignoring signals
        self._old: dict[int, Any] = {}

    def __enter__(self) -> "_Interrupts":
        if threading.current_thread() is threading.main_thread():
            self._old = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        return self

    def __exit__(self, *exc: object) -> None:
        for s, h in self._old.items():
            # interrupted and about to exit: a further Ctrl-C while the interpreter shuts down would
            # otherwise kill it (its handlers are reset then) and turn the exit code into the signal's
            signal.signal(s, signal.SIG_IGN if self.fired and self.exiting else h)

    def _on_signal(self, signum: int, frame: Any) -> None:
        if not self.fired:
            self.fired, self.signum = True, signum
            raise KeyboardInterrupt

    @property
    def exit_code(self) -> int:
        """128 + the signal: 130 for SIGINT, 143 for SIGTERM."""
        return 128 + int(self.signum)


def compare(scns: list, seeds: int, jobs: int | None, configs: list[dict[str, str]], planner: str | None,
            resolve: Callable, first_seed: int = 0, backend: str = "local", address: str | None = None,
            previous: dict[tuple, dict[str, Any]] | None = None,
            interrupts: _Interrupts | None = None) -> list[dict[str, Any]]:
    """→ one report (as `regress`) per configuration; seeds first_seed .. +seeds-1. Runs in `previous`
    (by `run_key`) are taken as they are; interrupted, each report holds the finished runs and
    `interrupted: true`."""
    from bridgeact.agent.plan import parse_param_overrides
    from bridgeact.parallel import TaskRunner

    keys, owner, done, work, slots = [], [], {}, [], []
    for ci, cfg in enumerate(configs):
        params = parse_param_overrides(cfg["param"].split(",")) if cfg.get("param") else {}
        for scn in scns:
            steps = resolve(scn, planner)
            for s in range(first_seed, first_seed + seeds):
                key = run_key(_file_of(scn), s, cfg, planner)
                keys.append(key)
                owner.append(ci)
                if previous and key in previous:
                    done[len(keys) - 1] = previous[key]
                else:
                    slots.append(len(keys) - 1)
                    work.append((scn, steps, s, cfg["policy"], cfg["grounder"], cfg["flow"], cfg["embodiment"],
                                 params))
    interrupted = False
    try:
        with TaskRunner(backend, jobs, address, desc="regress", unit="run") as runner:
            for i, r in runner.imap(_one, work):
                if r.get("interrupted"):  # a run stopped part-way (its Ctrl-C) is not a finished run
                    if interrupts is not None:
                        interrupts.fired = True
                    raise KeyboardInterrupt
                done[slots[i]] = {**r, "scenario_file": keys[slots[i]][0]}
    except KeyboardInterrupt:
        interrupted = True
    reports = []
    for ci, cfg in enumerate(configs):
        results = [done[j] for j in range(len(keys)) if owner[j] == ci and j in done]
        rep = _summarise(results, {**cfg, **({"planner": planner} if planner else {})}, seeds, first_seed)
        if interrupted:
            rep["interrupted"] = True
        reports.append(rep)
    return reports


def execute(scns: list, seeds: int, jobs: int | None, configs: list[dict[str, str]], planner: str | None,
            resolve: Callable, first_seed: int = 0, backend: str = "local", address: str | None = None,
            json_path: str | None = None, resume: bool = False, extra: dict[str, Any] | None = None,
            exiting: bool = False) -> int:
    """`bridgeact regress` after its options are checked: the runs (those not already in `json_path`
    with `resume`), the JSON (with `extra`'s top-level keys), the table → exit code (`finish`).
    `exiting`: the caller exits with that code at once (the CLI), so an interrupted run leaves SIGINT and
    SIGTERM ignored."""
    previous = previous_runs(json_path) if resume else None
    total = seeds * len(scns) * len(configs)
    with _Interrupts(exiting) as interrupts:
        reports = compare(scns, seeds, jobs, configs, planner, resolve, first_seed, backend, address,
                          previous, interrupts)
        return finish(reports, json_path, total, extra, interrupts.exit_code)


def regress(scns: list, seeds: int, jobs: int, policy: str, grounder: str, flow: str,
            planner: str | None, resolve: Callable, embodiment: str = RUN_DEFAULTS["embodiment"]) -> dict[str, Any]:
    cfg = {"policy": policy, "grounder": grounder, "flow": flow, "embodiment": embodiment, "param": ""}
    return compare(scns, seeds, jobs, [cfg], planner, resolve)[0]


def check_output(path: str | None) -> None:
    """Raise ValueError when `path` cannot be written (found before any run, not after them)."""
    if not path:
        return
    p = Path(path)
    if p.is_dir():
        raise ValueError(f"--json {path}: is a folder; give a file path, e.g. {p / 'regress.json'}.")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=p.parent, prefix=f".{p.name}.", suffix=".check"):
            pass
    except OSError as e:
        raise ValueError(f"--json {path}: cannot write there ({e.strerror or e}); choose a folder you "
                         "can write to.") from None


def write_json_atomic(path: str, obj: Any) -> None:
    """Write to a temp file beside `path`, then `os.replace` it: a reader never sees half a file."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(json.dumps(obj, indent=2) + "\n")
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it private; give it a normal file's mode
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@contextmanager
def _signals_held() -> Iterator[None]:
    """Ctrl-C and SIGTERM ignored while the results are written (a second Ctrl-C cannot cut it short)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def finish(reports: list[dict[str, Any]], json_path: str | None, total: int, extra: dict[str, Any] | None = None,
           interrupted_code: int = 130) -> int:
    """Write the report JSON (docs/contracts.md §5: the keys of the base configuration, the variants under "compare",
    then `extra`), print the table → exit code: 0 every run succeeded, 1 any failed, `interrupted_code`
    (128 + the signal) interrupted. `total`: the runs asked for."""
    obj = {**reports[0], **({"compare": reports[1:]} if len(reports) > 1 else {}), **(extra or {})}
    with _signals_held():
        if json_path:
            write_json_atomic(json_path, obj)
    print(format_table(reports[0]) if len(reports) == 1 else format_comparison(reports))
    finished = sum(len(r["results"]) for r in reports)
    if reports[0].get("interrupted"):
        print(f"\ninterrupted: {finished} of {total} runs finished"
              + (f" (in {json_path}; add --resume to run the rest)" if json_path else ""))
        return interrupted_code
    return 0 if all(r["success"] for rep in reports for r in rep["results"]) else 1
