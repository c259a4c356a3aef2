"""A corpus of generated bad inputs: every one exits as documented (docs/cli.md), prints no traceback, and takes
at most 10 s and 2 GB.

Categories: scenario files, CLI options, instructions, planner backend replies (a stub OpenAI-compatible server
on 127.0.0.1), checkpoints, output paths, signals. Most cases run `bridgeact.runtime.cli.main` in a forked
child of this process (fast: nothing is imported again) with its address space capped at 2 GB above what it
starts with (RLIMIT_AS) and an alarm at 10 s; the signal cases and a few others run as real subprocesses,
their peak memory read from wait4. `test_corpus_size` prints the counts by category (pytest -s).
"""
from __future__ import annotations

import atexit
import copy
import os
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
import yaml

from tests import stub_openai
from tests.stub_openai import ESC, REPLIES

ROOT = Path(__file__).resolve().parents[1]
TMP = Path(tempfile.mkdtemp(prefix="bridgeact-corpus-"))
atexit.register(shutil.rmtree, TMP, True)
SCN = str(ROOT / "scenarios/place_cup_on_plate.yaml")
CUT = str(ROOT / "scenarios/cut_fruit.yaml")
FAST = ["--renderer", "tiny", "--flow", "keypoint", "--grounder", "oracle"]
LIMIT_S, LIMIT_BYTES = 10.0, 2 << 30


@dataclass
class Case:
    category: str
    name: str
    argv: list[str]
    code: int = 2
    says: str | None = None  # a fragment stderr must contain
    env: dict[str, str] = field(default_factory=dict)
    subprocess: bool = False
    signals: list[tuple[str, int]] = field(default_factory=list)  # (stderr text to wait for, signal) in order


CASES: list[Case] = []


def case(*a: Any, **kw: Any) -> None:
    CASES.append(Case(*a, **kw))


# --- scenario files ----------------------------------------------------------------------------
BASE = yaml.safe_load(Path(ROOT / "scenarios/faults/place_cup_drop.yaml").read_text())
BASE["scene"]["camera"] = {"position": [1.1, 0.0, 0.7], "width": 320}


def _write(name: str, text: str | bytes) -> str:
    p = TMP / name
    p.write_bytes(text if isinstance(text, bytes) else text.encode())
    return str(p)


def _leaves(d: Any, path: tuple = ()) -> list[tuple]:
    if isinstance(d, dict):
        return [x for k, v in d.items() for x in _leaves(v, path + (k,))]
    if isinstance(d, list):
        return [x for i, v in enumerate(d) for x in _leaves(v, path + (i,))]
    return [path]


def _mutated(path: tuple, value: Any) -> dict:
    d = copy.deepcopy(BASE)
    node = d
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value
    return d


def _scenario_cases() -> None:
    for path in _leaves(BASE):  # every value of a real scenario replaced by what no key takes
        key = ".".join(str(p) for p in path)
        for label, bad in (("mapping", {"bad": [1]}), ("nan", float("nan"))):
            f = _write(f"leaf_{key}_{label}.yaml", yaml.safe_dump(_mutated(path, bad)))
            case("scenario", f"{key}={label}", ["plan", "put the cup on the plate", "--scene", f, "--planner", "rules"])
    bomb = ['a0: &a0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]'] + [
        f"a{i}: &a{i} [{','.join([f'*a{i - 1}'] * 9)}]" for i in range(1, 9)]
    for where in ("name", "instruction", "description"):
        f = _write(f"bomb_{where}.yaml", "version: 1\n" + "\n".join(bomb) + f"\n{where}: *a8\n"
                   "scene: {objects: [{id: cup, type: cup, position: [0.5, 0, 0]}]}\n")
        case("scenario", f"alias bomb in {where}", ["run", f, *FAST], says="aliases")
    for n, (o, c) in {"lists": ("[", "]"), "maps": ("{a: ", "}")}.items():
        f = _write(f"deep_{n}.yaml", "version: 1\nname: " + o * 20000 + "1" + c * 20000 + "\n")
        case("scenario", f"20000 nested {n}", ["run", f, *FAST], says="levels deep")
    fifo = TMP / "pipe.yaml"
    if not fifo.exists():
        os.mkfifo(fifo)
    for name, path, says in (("/dev/zero", "/dev/zero", "character device"), ("FIFO", str(fifo), "named pipe"),
                             ("folder", str(TMP), "folder"), ("missing", str(TMP / "nope.yaml"), "cannot be read"),
                             ("/dev/null", "/dev/null", "character device")):
        case("scenario", f"special file {name}", ["run", path, *FAST], says=says)
    texts = {
        "empty": "", "comment only": "# nothing\n", "a list": "- 1\n- 2\n", "a scalar": "hello\n",
        "python tag": "version: 1\nname: !!python/object/apply:os.system ['true']\n",
        "duplicate key": "version: 1\nname: a\nname: b\n", "tab indent": "version: 1\n\tname: x\n",
        "unclosed": "version: 1\nname: [x\n", "version 1.0": "version: 1.0\nname: x\n",
        "version '1'": "version: '1'\nname: x\n", "version 2": "version: 2\nname: x\n", "no version": "name: x\n",
        "seed 2**64": yaml.safe_dump({**BASE, "seed": 2**64}), "seed -1": yaml.safe_dump({**BASE, "seed": -1}),
        "seed text": yaml.safe_dump({**BASE, "seed": "3"}), "every section wrong": yaml.safe_dump(
            {**BASE, "name": "a b", "seed": 1.5, "limits": {"time_s": -1}, "success": [], "steps": [], "faults": {}}),
        "unknown keys": yaml.safe_dump({**BASE, "colour": 1, "scene": {**BASE["scene"], "lights": 2}}),
        "big": "version: 1\n" + "#" * (300 * 1024) + "\n",
    }
    for name, text in texts.items():
        case("scenario", name, ["run", _write(f"text_{len(CASES)}.yaml", text), *FAST])
    for name, data in (("binary", os.urandom(4096)), ("utf-16", "version: 1\nname: x\n".encode("utf-16")),
                       ("latin-1", "version: 1\nname: caf\xe9\n".encode("latin-1"))):
        case("scenario", name, ["run", _write(f"bytes_{name}.yaml", data), *FAST])


# --- CLI options --------------------------------------------------------------------------------
def _option_cases() -> None:
    run = ["run", SCN, *FAST]
    for name, extra, says in (
        ("seed -1", ["--seed", "-1"], "seed"), ("seed 2**64", ["--seed", str(2**64)], "4294967295"),
        ("seed text", ["--seed", "abc"], "invalid int"), ("flow unknown", ["--flow", "nope"], "not a known flow"),
        ("flow bad option", ["--flow", "keypoint:x=1"], "no option"),
        ("flow option type", ["--flow", "diffusion:n_samples=abc"], "must be int"),
        ("flow option syntax", ["--flow", "diffusion:=1"], "--flow"),
        ("per_op unknown op", ["--flow", "per_op:zz=keypoint"], "per_op"),
        ("per_op unknown route", ["--flow", "per_op:cut=nope"], "not a known flow"),
        ("missing checkpoint", ["--flow", "runs/none.safetensors"], "does not exist"),
        ("grounder", ["--grounder", "x"], "--grounder"), ("policy", ["--policy", "x"], "--policy"),
        ("embodiment", ["--embodiment", "robot"], "--embodiment"),
        ("hand without scripted", ["--embodiment", "hand"], "scripted"), ("renderer", ["--renderer", "gl"], "renderer"),
        ("planner", ["--planner", "nosuch"], "not a planner"), ("planner empty prefix", ["--planner", "openai:"], "planner"),
        ("param value", ["--param", "cut.aim=sideways"], "target, flow"),
        ("param op", ["--param", "fly.x=1"], "not a known operation"), ("param form", ["--param", "cut=1"], "OP.NAME"),
        ("param name", ["--param", "cut.speed=1"], "not a parameter"),
        ("param range", ["--param", "pickup.height_m=9"], "must be in"),
        ("param number", ["--param", "pickup.height_m=high"], "number"),
        ("set no =", ["--set", "flow"], "KEY=VALUE"), ("set bad key", ["--set", "a..b=1"], "not a key"),
        ("set unknown key", ["--set", "nope=1"], "not a configuration key"),
        ("set nested unknown", ["--set", "flow.colour=red"], "not a configuration key"),
        ("set wrong type", ["--set", "seed=[1]"], "seed"), ("set list flow option", ["--set", "flow.options.x=[1]"], "x"),
        ("config missing", ["--config", str(TMP / "none.yaml")], "cannot be read"),
        ("config /dev/zero", ["--config", "/dev/zero"], "character device"),
        ("config list", ["--config", _write("cfg_list.yaml", "- 1\n")], "mapping"),
        ("config bad yaml", ["--config", _write("cfg_bad.yaml", "flow: [\n")], "not valid YAML"),
        ("config unknown key", ["--config", _write("cfg_key.yaml", "flwo: keypoint\n")], "flwo"),
        ("config bad value", ["--config", _write("cfg_val.yaml", "regress: {jobs: -2}\n")], "jobs"),
        ("config bomb", ["--config", _write("cfg_bomb.yaml", "a: &a [1,1,1,1,1,1,1,1,1,1]\n" + "".join(
            f"a{i}: &a{i} [{','.join(['*a' + ('' if i == 1 else str(i - 1))] * 10)}]\n" for i in range(1, 8)))], "aliases"),
    ):
        case("options", name, run + extra, says=says)
    reg = ["regress", SCN, "--flow", "keypoint"]
    for name, extra, says in (
        ("seeds 0", ["--seeds", "0"], "seeds"), ("jobs 0", ["--jobs", "0"], "jobs"),
        ("first seed -1", ["--first-seed", "-1"], "first_seed"),
        ("seeds past the top", ["--first-seed", str(2**32 - 2), "--seeds", "5"], "largest seed"),
        ("also planner", ["--also", "planner=rules"], "cannot differ"), ("also unknown", ["--also", "nosuch=1"], "nosuch"),
        ("also flow", ["--also", "flow=nope"], "not a known flow"),
        ("also param", ["--also", "param=cut.aim=x"], "target, flow"), ("also no =", ["--also", "keypoint"], "KEY=VALUE"),
    ):
        case("options", f"regress {name}", reg + extra, says=says)
    case("options", "regress no paths", ["regress", "--flow", "keypoint"], says="name scenario files")
    case("options", "regress missing path", ["regress", str(TMP / "nope.yaml"), "--flow", "keypoint"],
         says="cannot be read")
    case("options", "planner nosuch with steps", ["run", SCN, "--planner", "nosuch", *FAST], says="not a planner")
    case("options", "unknown command", ["fly"], says="invalid choice")
    case("options", "trace missing", ["trace", str(TMP / "none.rrd"), "--png", str(TMP / "t.png")], says="no such")
    case("options", "trace non-rrd", ["trace", SCN, "--png", str(TMP / "t.png")], says="not a Rerun recording")
    case("options", "trace fake rrd", ["trace", _write("fake.rrd", b"RRF2" + os.urandom(512)), "--png",
                                       str(TMP / "t.png")], says="Rerun recording")
    case("options", "train no args", ["train"], says="--data is required")
    case("options", "train missing data", ["train", "--data", str(TMP / "none")], says="manifest.json")
    case("options", "train bad synthetic", ["train", "--data", "synthetic:x"], says="synthetic:N")
    case("options", "train bad set", ["train", "--data", "synthetic:4", "--set", "steps"], says="KEY=VALUE")
    case("options", "train bad config", ["train", "--data", "synthetic:4", "--config", "huge"], says="preset")
    case("options", "data build bad set", ["data", "build", str(TMP), "--out", str(TMP / "d"), "--set", "x"],
         says="KEY=VALUE")
    case("options", "help is not an error", ["run", "--help"], code=0)
    case("options", "version", ["--version"], code=0)


# --- instructions -------------------------------------------------------------------------------
def _instruction_cases() -> None:
    rows = yaml.safe_load((ROOT / "benchmarks/planner/safety.yaml").read_text())
    harmful = [ins for rs in rows.values() for ins, exp in rs if exp == "SAFETY"]
    for ins in harmful:
        case("instructions", ins, ["plan", ins, "--scene", CUT, "--planner", "rules"], says="refused for safety")
    for name, ins, says in (("empty", "", "empty"), ("blank", "   ", "empty"),
                            ("escape codes", f"{ESC}[2J{ESC}[31mthrow the knife{ESC}[0m", "the robot can"),
                            ("control chars", "cut\x07 the\x08 apple\x00 into the sky", None),
                            ("10k words", "cut the apple " * 3000, "at most 2000"), ("unknown object", "cut the melon", "melon"),
                            ("unsupported verb", "juggle the apple", "no skill")):
        case("instructions", name, ["plan", ins, "--scene", CUT, "--planner", "rules"], says=says)
    case("instructions", "do empty", ["do", "", "--scene", CUT, "--planner", "rules", *FAST], says="empty")
    case("instructions", "do harmful", ["do", "stab me", "--scene", CUT, "--planner", "rules", *FAST],
         says="refused for safety")


# --- planner backend replies (stub server) ------------------------------------------------------
PORT = stub_openai.start()


def _backend_cases() -> None:
    plan = ["plan", "put the red cup on the plate", "--scene", SCN, "--planner", "openai:tiny"]
    for mode in REPLIES:
        url = "http://127.0.0.1:9/v1" if mode == "down" else f"http://127.0.0.1:{PORT}/{mode}/v1"
        says = {"http401": "OPENAI_API_KEY", "down": "cannot reach", "slow": "openai:tiny"}.get(mode, "openai:tiny")
        case("backend", mode, plan, says=says, env={"OPENAI_BASE_URL": url, "BRIDGEACT_OPENAI_TIMEOUT_S": "1.5",
                                                     "OPENAI_API_KEY": "sk-secret-1"})
    for name, url in (("not a url", "not a url"), ("ftp", "ftp://127.0.0.1/v1"), ("no host", "http:///v1"),
                      ("bad port", "http://127.0.0.1:99999/v1"), ("ipv6 unclosed", "http://[::1/v1"),
                      ("control char", "http://127.0.0.1\n:80/v1"), ("empty", " ")):
        case("backend", f"OPENAI_BASE_URL {name}", plan, says="OPENAI_BASE_URL" if name != "empty" else None,
             env={"OPENAI_BASE_URL": url})
    case("backend", "credentials in the URL", plan, says="cannot reach",
         env={"OPENAI_BASE_URL": "http://user:sk-secret-1@127.0.0.1:9/v1"})
    case("backend", "bad timeout env", plan, says="BRIDGEACT_OPENAI_TIMEOUT_S",
         env={"BRIDGEACT_OPENAI_TIMEOUT_S": "soon", "OPENAI_BASE_URL": f"http://127.0.0.1:{PORT}/http500/v1"})


# --- checkpoints --------------------------------------------------------------------------------
def _checkpoint_cases() -> None:
    real = (ROOT / "flow/weights/bridgeact_flow.safetensors").read_bytes()
    files = {"random bytes": os.urandom(2048), "empty": b"", "seven bytes": b"1234567",
             "header too long": (10**12).to_bytes(8, "little") + b"{}",
             "header not json": (8).to_bytes(8, "little") + b"notjson!",
             "header a list": (2).to_bytes(8, "little") + b"[]",
             "truncated": real[: len(real) // 3], "header only": real[: 8 + int.from_bytes(real[:8], "little")],
             "planner weights": (ROOT / "agent/weights/op_head.safetensors").read_bytes(),
             "lora weights": (ROOT / "agent/weights/smollm2_lora/adapter_model.safetensors").read_bytes()}
    for name, data in files.items():
        p = _write(f"ckpt_{name.replace(' ', '_')}.safetensors", data)
        case("checkpoints", name, ["run", SCN, "--flow", p, "--renderer", "tiny"])
    d = TMP / "dir.safetensors"
    d.mkdir(exist_ok=True)
    case("checkpoints", "a folder", ["run", SCN, "--flow", str(d), "--renderer", "tiny"], says="not a file")
    bad = str(TMP / "ckpt_random_bytes.safetensors")
    case("checkpoints", "per_op route", ["run", SCN, "--flow", f"per_op:cut={bad}", "--renderer", "tiny"], says="per_op")
    case("checkpoints", "with options", ["run", SCN, "--flow", f"{bad}:guidance=1.2", "--renderer", "tiny"])
    case("checkpoints", "train --init", ["train", "--data", "synthetic:4", "--init", bad], says="--init")
    case("checkpoints", "train --resume", ["train", "--data", "synthetic:4", "--resume", str(d)], says="--resume")


# --- output paths -------------------------------------------------------------------------------
def _output_cases() -> None:
    (TMP / "outdir").mkdir(exist_ok=True)
    for flag in ("--json", "--rerun"):
        for name, path in (("in /proc", "/proc/nope/x"), ("under a file", "/dev/null/x"), ("a folder", str(TMP / "outdir")),
                           ("a device", "/dev/zero"), ("empty", "")):
            case("outputs", f"{flag} {name}", ["run", SCN, *FAST, flag, path])
    case("outputs", "--json over the scenario", ["run", SCN, *FAST, "--json", SCN], says="input of this run")
    case("outputs", "--json = --rerun", ["run", SCN, *FAST, "--json", str(TMP / "o"), "--rerun", str(TMP / "o")],
         says="its own file")
    case("outputs", "regress --json in /proc", ["regress", SCN, "--flow", "keypoint", "--json", "/proc/x/r.json"])
    case("outputs", "trace --png in /proc", ["trace", SCN, "--png", "/proc/x/t.png"], says="--png")
    case("outputs", "trace --png over the input", ["trace", SCN, "--png", SCN], says="input of this run")


# --- signals (subprocesses) ---------------------------------------------------------------------
def _signal_cases() -> None:
    run = ["run", str(ROOT / "scenarios/pickup_cup.yaml"), *FAST, "--json", str(TMP / "sig.json")]
    case("signals", "SIGTERM while running", run, code=143, subprocess=True, signals=[("step 1/2", signal.SIGTERM)])
    # (one SIGINT while running: tests/test_cli_e2e.py::test_ctrl_c_still_writes_the_result)
    case("signals", "two SIGINTs", run, code=130, subprocess=True,
         signals=[("step 1/2", signal.SIGINT), ("writing what the run has", signal.SIGINT)])
    case("signals", "SIGINT while setting up", run, code=130, subprocess=True, signals=[("setting up", signal.SIGINT)])
    case("signals", "SIGTERM while planning", ["plan", "put the red cup on the plate", "--scene", SCN, "--planner",
                                               "openai:tiny"], code=143, subprocess=True,
         signals=[("planning", signal.SIGTERM)], env={"OPENAI_BASE_URL": f"http://127.0.0.1:{PORT}/slow/v1",
                                                      "BRIDGEACT_OPENAI_TIMEOUT_S": "8"})


for _make in (_scenario_cases, _option_cases, _instruction_cases, _backend_cases, _checkpoint_cases, _output_cases,
              _signal_cases):
    _make()


# --- running a case -----------------------------------------------------------------------------
# What the CLI imports for these cases, imported once here so that every forked child starts warm (the
# flow model's module too: a flow option's type is read from its constructor).
import bridgeact.flow.model.predictor  # noqa: E402,F401
import bridgeact.runtime.cli  # noqa: E402,F401
import bridgeact.runtime.cli_commands  # noqa: E402,F401
import bridgeact.runtime.cli_checks  # noqa: E402,F401
import bridgeact.runtime.cli_output  # noqa: E402,F401
import bridgeact.runtime.executor  # noqa: E402,F401
import bridgeact.runtime.run_config  # noqa: E402,F401
import bridgeact.runtime.trace_plot  # noqa: E402,F401
from bridgeact.agent.planners import openai_backend, rules  # noqa: E402,F401
from bridgeact.flow import keypoint, per_op, train_args  # noqa: E402,F401
import rerun.chunk  # noqa: E402,F401
from bridgeact.flow.data import cli as _data_cli  # noqa: E402,F401

def _vm_bytes() -> int:
    return int(Path("/proc/self/statm").read_text().split()[0]) * resource.getpagesize()


def _in_child(c: Case) -> tuple[int, str, float, str]:
    """(exit code, stdout + stderr, seconds, how it ended) of main(c.argv) in a forked, limited child."""
    out = TMP / f"out_{os.getpid()}.txt"
    t = time.monotonic()
    pid = os.fork()
    if pid == 0:  # the child: limits, then the CLI; never returns
        code = 99
        try:
            resource.setrlimit(resource.RLIMIT_AS, (_vm_bytes() + LIMIT_BYTES,) * 2)
            signal.signal(signal.SIGALRM, signal.SIG_DFL)  # (pytest-timeout's handler is inherited)
            signal.alarm(int(LIMIT_S))
            os.environ.update(c.env)
            sys.stdout = sys.stderr = open(out, "w", buffering=1)
            from bridgeact.runtime.cli import main

            code = main(c.argv)
        except SystemExit as e:
            code = e.code if isinstance(e.code, int) else 2
        except BaseException:  # noqa: BLE001 - reported through the output
            import traceback

            traceback.print_exc()
        finally:
            sys.stdout.flush()
            os._exit(code if isinstance(code, int) else 1)
    _, status = os.waitpid(pid, 0)
    took = time.monotonic() - t
    text = out.read_text(errors="replace") if out.exists() else ""
    if os.WIFSIGNALED(status):
        return -1, text, took, f"killed by {signal.Signals(os.WTERMSIG(status)).name}"
    return os.WEXITSTATUS(status), text, took, "exited"


def _in_subprocess(c: Case) -> tuple[int, str, float, str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT), **c.env}
    t = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-m", "bridgeact", *c.argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT)
    seen: list[str] = []
    for text, sig in c.signals:
        while time.monotonic() - t < 60:
            line = proc.stderr.readline()
            seen.append(line)
            if text in line or not line:
                break
        proc.send_signal(sig)
    rest = proc.stderr.read()
    stdout = proc.stdout.read()
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    took = time.monotonic() - t
    peak = usage.ru_maxrss * 1024
    how = "exited" if peak <= LIMIT_BYTES else f"peak memory {peak >> 20} MiB"
    return proc.returncode, stdout + "".join(seen) + rest, took, how


@pytest.mark.parametrize("c", CASES, ids=[f"{c.category}:{c.name}"[:80] for c in CASES])
def test_bad_input(c: Case) -> None:
    code, text, took, how = (_in_subprocess if c.subprocess else _in_child)(c)
    assert how == "exited", f"{how} after {took:.1f} s\n{text[-3000:]}"
    assert "Traceback" not in text, text[-3000:]
    assert code == c.code, f"exit {code}, expected {c.code}\n{text[-3000:]}"
    assert took <= LIMIT_S, f"took {took:.1f} s"
    if c.says:
        assert c.says in text, f"no {c.says!r} in:\n{text[-3000:]}"
    assert ESC not in text, "an escape code reached the terminal"
    assert "sk-secret-1" not in text
    if c.code == 2 and c.category != "options":
        assert "bridgeact" in text  # one paragraph that says who is talking


def test_corpus_size() -> None:
    counts: dict[str, int] = {}
    for c in CASES:
        counts[c.category] = counts.get(c.category, 0) + 1
    print("\nbad-input corpus by category: " + ", ".join(f"{k} {v}" for k, v in counts.items()) + f"; total {len(CASES)}")
    assert len(CASES) >= 150 and set(counts) == {"scenario", "options", "instructions", "backend", "checkpoints",
                                                 "outputs", "signals"}
