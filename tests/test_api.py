"""The Python API (docs/api.md): the page's example runs as written; `import bridgeact` stays light;
`run_scenario(...).to_json()` is the result JSON of `bridgeact run --json`; bad input raises."""
import json
import os
import re
import subprocess
import sys

import pytest

from tests.conftest import ROOT


def _env() -> dict:
    return {**os.environ, "PYTHONPATH": str(ROOT)}  # this checkout's bridgeact, from any directory


def test_the_docs_example_runs(tmp_path):
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "docs/api.md").read_text(), re.S)
    assert blocks, "docs/api.md has no python example"
    for k, code in enumerate(blocks[:1] + [b for b in blocks[1:] if "gymnasium" not in b or _has("gymnasium")]):
        f = tmp_path / f"example{k}.py"
        f.write_text(code)
        p = subprocess.run([sys.executable, str(f)], cwd=tmp_path, env=_env(), capture_output=True, text=True,
                           timeout=240)
        assert p.returncode == 0, p.stderr[-3000:]
        if k == 0:
            assert p.stdout.splitlines()[:3] == ["True", "['grasp', 'pickup']", "[('grasp', 'cup'), ('place', 'plate')]"]
            assert "refused:" in p.stdout


def _has(module: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(module) is not None


def test_import_is_light_and_attributes_are_lazy():
    code = ("import sys, bridgeact; heavy = [m for m in ('numpy', 'torch', 'pybullet', 'bridgeact.api') "
            "if m in sys.modules]; print(heavy); print(callable(bridgeact.run_scenario), 'bridgeact.api' in sys.modules);"
            "print(hasattr(bridgeact, 'nope'))")
    p = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=60)
    assert p.stdout.split("\n")[:3] == ["[]", "True True", "False"], p.stderr


def test_run_scenario_json_is_the_cli_json(tmp_path):
    import bridgeact

    out = tmp_path / "cli.json"
    args = ["--seed", "1", "--flow", "keypoint", "--grounder", "oracle", "--json", str(out)]
    p = subprocess.run([sys.executable, "-m", "bridgeact", "run", "scenarios/pickup_cup.yaml", *args], cwd=ROOT,
                       capture_output=True, text=True, timeout=240)
    assert p.returncode == 0, p.stderr
    r = bridgeact.run_scenario(ROOT / "scenarios/pickup_cup.yaml", seed=1, flow="keypoint", grounder="oracle")
    assert r.success and r.failure is None
    def drop(d: dict) -> dict:  # what differs between two runs: the wall time, the time of the run
        d = {k: v for k, v in d.items() if k != "wall_time_s"}
        d["provenance"] = {k: v for k, v in d["provenance"].items() if k not in ("time_utc", "argv")}
        return d

    assert drop(json.loads(r.to_json())) == drop(json.loads(out.read_text()))
    assert r.data["provenance"]["argv"][:2] == ["run", str(ROOT / "scenarios/pickup_cup.yaml")]
    assert "--flow" in r.data["provenance"]["argv"]


def test_bad_input_raises_value_errors():
    import bridgeact
    from bridgeact.agent.plan import PlanRefusal

    with pytest.raises(ValueError, match="--flow: `nope`"):
        bridgeact.run_scenario("pickup_cup", flow="nope")
    with pytest.raises(ValueError, match="cannot be read"):
        bridgeact.run_scenario("no_such_scenario")
    with pytest.raises(ValueError, match="cut.aim"):
        bridgeact.run_scenario("cut_fruit", params={"cut": {"aim": "sideways"}})
    with pytest.raises(PlanRefusal):
        bridgeact.plan("paint the wall", "pickup_cup", planner="rules")


def test_generate_matches_the_cli_and_rejects_bad_arguments(tmp_path):
    import bridgeact
    from bridgeact.runtime.generate.cli import main as generate_cli

    scenes = bridgeact.generate(["push", "pull"], count=2, seed=3, split="test", out=tmp_path / "api")
    assert [s.name for s in scenes] == ["push_test_s3_0000", "push_test_s3_0001", "pull_test_s3_0000",
                                        "pull_test_s3_0001"]
    assert generate_cli(["--ops", "push,pull", "--count", "2", "--seed", "3", "--split", "test",
                         "--out", str(tmp_path / "cli"), "--quiet"]) == 0
    for s in scenes:
        assert (tmp_path / "api" / f"{s.name}.yaml").read_text() == (tmp_path / "cli" / f"{s.name}.yaml").read_text() == s.yaml
        assert s.load().name == s.name
    for kwargs, what in [({"ops": "fly"}, "`ops`"), ({"count": 0}, "`count`"), ({"seed": -1}, "`seed`"),
                         ({"split": "val"}, "`split`"), ({"count": True}, "`count`")]:
        with pytest.raises(ValueError, match=what):
            bridgeact.generate(**{"ops": "press", **kwargs})
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(ValueError, match="`out`"):
        bridgeact.generate("press", out=blocker / "sub")
