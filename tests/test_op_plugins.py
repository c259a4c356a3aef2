"""Each op one plugin: every shipped op module declares its parts, the affordance vocabulary matches the
plugins, a toy op added as one module (tests/toy_op.py) is validated, planned and built into a tree, and
every parameter default is read from the spec."""
from __future__ import annotations

import ast
import importlib
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from bridgeact.skills.plugin import FlowOp, OpPlugin
from bridgeact.skills.registry import OPS, op_spec
from bridgeact.skills.state import StepState
from bridgeact.spec import ObjectSpec, Step
from bridgeact.spec.ops import AFFORDANCES, OpSpec

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ("grasp", *AFFORDANCES)


def test_every_shipped_op_is_one_module_declaring_its_parts():
    assert OPS.names() == SHIPPED
    for name in SHIPPED:
        module = importlib.import_module(f"bridgeact.skills.ops.{name}")
        plugin = OPS.get(name)
        assert plugin is module.PLUGIN and isinstance(plugin, OpPlugin)
        assert isinstance(plugin.spec, OpSpec) and plugin.spec.name == name and plugin.spec.description
        assert name.replace("_", " ") in plugin.task_text("hand", "red cup")  # the data engine's template
        if name == "grasp":
            assert not isinstance(plugin, FlowOp)
            continue
        assert isinstance(plugin, FlowOp)
        own = {k for cls in type(plugin).__mro__ if cls not in (FlowOp, OpPlugin, object) for k in vars(cls)}
        assert "post_condition" in own, f"{name} declares no post-condition"
        assert plugin.spec.params == AFFORDANCES[name]  # its parameters: the affordance vocabulary's


def test_the_affordance_vocabulary_is_every_op_but_grasp():
    assert set(AFFORDANCES) == set(OPS.names()) - {"grasp"}
    from bridgeact.flow.data.annotate import PROMPT
    from bridgeact.flow.per_op import PerOpFlow

    assert all(op in PROMPT for op in AFFORDANCES) and set(PerOpFlow.extra_options) == set(AFFORDANCES)


def test_no_op_name_is_tested_in_the_generic_skill_code():
    """Generic code asks the op (its spec, its hooks): no comparison of an `.op` with an op's name outside
    the op modules."""
    names = set(SHIPPED)
    for path in sorted((ROOT / "skills").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.Compare):
                continue
            sides = [node.left, *node.comparators]
            on_op = any(isinstance(x, ast.Attribute) and x.attr == "op" for x in sides)
            consts = {c.value for x in sides for c in ast.walk(x) if isinstance(c, ast.Constant)}
            assert not (on_op and consts & names), f"skills/{path.name}:{node.lineno}: {ast.unparse(node)}"


def _scene():
    return [ObjectSpec("cup", "cup", (0.5, 0.0, 0.0), (1, 0, 0), "red"),
            ObjectSpec("plate", "plate", (0.5, 0.2, 0.0), (1, 1, 1), "white")]


def test_a_toy_op_is_validated_planned_and_built_into_a_tree(toy):
    from bridgeact.agent.plan import PlanError, canonicalize, validate_steps
    from bridgeact.agent.planners.prompt import action_lines
    from bridgeact.skills.context import SkillContext
    from bridgeact.skills.tree import build_tree

    objects = _scene()
    steps = canonicalize(validate_steps([{"op": "raise", "target": "cup", "params": {"height_m": 0.05}}], objects),
                         objects)
    assert [(s.op, s.target) for s in steps] == [("grasp", "cup"), ("raise", "cup")]  # it holds its target
    assert any(line.startswith("- raise TARGET: lift the held target") for line in action_lines())  # the prompt
    with pytest.raises(PlanError, match="Parameters: height_m"):
        validate_steps([{"op": "raise", "target": "cup", "params": {"speed": 1.0}}], objects)
    with pytest.raises(PlanError, match="must be in"):
        validate_steps([{"op": "raise", "target": "cup", "params": {"height_m": 2.0}}], objects)
    with pytest.raises(PlanError, match="cannot act on"):
        validate_steps([{"op": "raise", "target": "plate2"}], objects + [ObjectSpec("plate2", "hook", (0.6, 0, 0), (1, 1, 1))])
    ctx = SkillContext(robot=None, grounder=None, flow=None, objects={o.id: o.scene_object() for o in objects})
    root = build_tree(ctx, steps)
    names = [n.name for n in root.iterate()]
    assert "1: raise cup [regrasp once]" in names and "Execute flow" in names and "Re-predict flow" in names
    loop = next(n for n in root.iterate() if n.name == "Follow waypoints")
    assert loop.constrain is toy.straight_up


def test_the_toy_ops_constraint_keeps_only_the_flows_height(toy):
    T0 = np.eye(4)
    T0[:3, 3] = [0.5, 0.0, 0.2]
    W = np.eye(4)
    W[:3, :3] = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])  # the flow turned the hand and drifted it
    W[:3, 3] = [0.55, 0.03, 0.26]
    (V,) = toy.straight_up([W], T0)
    assert np.allclose(V[:3, :3], np.eye(3)) and np.allclose(V[:3, 3], [0.5, 0.0, 0.26])


# --- defaults: read from the spec, nowhere else ----------------------------------------------------------

def _literal(node: ast.AST) -> bool:
    try:
        ast.literal_eval(node)
        return True
    except ValueError:
        return False


def test_no_consumer_restates_a_parameter_default():
    """A `.get("<parameter name>", <literal>)` anywhere (a step's params, a query's) would be a second default
    (a default read from elsewhere, as the scene loader's `LightSpec().direction`, is not one)."""
    names = {p.name for ps in AFFORDANCES.values() for p in ps}
    for folder in ("skills", "flow", "runtime", "agent"):
        for path in (ROOT / folder).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "get"
                        and len(node.args) == 2 and isinstance(node.args[0], ast.Constant)
                        and node.args[0].value in names and _literal(node.args[1])):
                    raise AssertionError(f"{path.relative_to(ROOT)}:{node.lineno}: {ast.unparse(node)}")


def _query(op: str, params: dict):
    from bridgeact.flow.base import FlowQuery

    rng = np.random.default_rng(0)
    target = (rng.normal(scale=0.02, size=(32, 3)) + [0.6, 0.0, 0.05]).astype(np.float32)
    tool = (rng.normal(scale=0.01, size=(96, 3)) + [0.6, 0.0, 0.12]).astype(np.float32)
    scene = np.c_[target, np.ones_like(target)].astype(np.float32)
    return FlowQuery(scene=scene, tool=tool, target=target, text=op, op=op, params=params)


@pytest.mark.parametrize("op", [op for op, ps in AFFORDANCES.items() if ps and op not in ("hang_on", "cut", "place")])
def test_the_keypoint_baseline_reads_the_specs_defaults(op):
    """No parameters given ≡ the spec's defaults given: a consumer with a default of its own would differ."""
    from bridgeact.flow.keypoint import KeypointFlow

    kp = KeypointFlow()
    given = {p.name: p.default for p in AFFORDANCES[op]}
    assert np.array_equal(kp.predict(_query(op, {})), kp.predict(_query(op, given)))
    if op in ("open", "close"):  # a drawer moves DRAWER_TRAVEL_M; `fraction` is a hinged door's
        return
    other = {p.name: (p.default * 0.5 if p.type is float else next(c for c in p.choices if c != p.default))
             for p in AFFORDANCES[op]}
    assert not np.array_equal(kp.predict(_query(op, {})), kp.predict(_query(op, other)))  # the parameter matters


class _Robot:
    def __init__(self, T):
        self.T, self.sim_time = T, 0.0

    def tcp(self):
        return self.T

    def gripper_width(self):
        return 0.02


def _judge(op: str, params: dict, T: np.ndarray, kind: str = "drawer") -> str | None:
    state = StepState(0, T_start=np.eye(4), target0=np.array([0.7, 0.0, 0.1]))
    ctx = SimpleNamespace(robot=_Robot(T), objects={"d": SimpleNamespace(type=kind)}, text=lambda oid: f"white {kind}")
    return OPS.get(op).post_condition(ctx, state, Step(op, "d", params=params))()


@pytest.mark.parametrize("op,name,hand", [("pull", "distance_m", "x"), ("pour", "angle_deg", "turn")])
def test_post_conditions_read_the_specs_defaults(op, name, hand):
    """The same judgement with no parameter as with the spec's default, for hands around the threshold."""
    default = op_spec(op).param(name).default
    for k in np.linspace(0.3, 1.3, 21):
        T = np.eye(4)
        if hand == "x":
            T[0, 3] = -k * default  # toward the robot
        else:
            from scipy.spatial.transform import Rotation

            T[:3, :3] = Rotation.from_euler("y", k * default, degrees=True).as_matrix()
        assert _judge(op, {}, T) == _judge(op, {name: default}, T)


def test_the_pull_default_is_one_value_everywhere():
    """pull.distance_m: the spec's 0.12 in the post-condition (90 % of it for a drawer), the keypoint
    baseline and the scripted demonstrator alike."""
    from bridgeact.flow.keypoint import KeypointFlow
    from bridgeact.skills.registry import param

    assert op_spec("pull").param("distance_m").default == 0.12 == param(Step("pull", "d"), "distance_m")
    T = np.eye(4)
    T[0, 3] = -0.9 * 0.12 - 1e-4
    assert _judge("pull", {}, T) is None and _judge("pull", {"distance_m": 0.15}, T) is not None
    flow = KeypointFlow().predict(_query("pull", {}))
    moved = np.linalg.norm(flow[:96, -1].mean(0) - flow[:96, 0].mean(0))
    assert moved == pytest.approx(0.12, abs=1e-5)
    src = (ROOT / "runtime/scripted/pull.py").read_text()
    assert 'param(step, "distance_m")' in src and "0.12" not in src and "0.15" not in src
