"""BridgeACT runtime: natural-language commands → traceable Franka motion from learned affordances.

The Python API (docs/api.md), loaded on first use so that `import bridgeact` stays light:

    import bridgeact
    bridgeact.run_scenario("pickup_cup", seed=1).success
    bridgeact.plan("pick up the cup", "pickup_cup").steps
    bridgeact.generate("pour", count=3, seed=0, split="train")  # generated scenes (docs/generator.md)

The layers are sub-packages of this one: `bridgeact.spec` (the shared vocabulary), `bridgeact.geometry`,
`bridgeact.grounding`, `bridgeact.flow`, `bridgeact.skills`, `bridgeact.agent` and `bridgeact.runtime`,
with `bridgeact.parallel` (where tasks run) and `bridgeact.scenarios` (the shipped scenario files). In a
source checkout the layer folders stand beside this one, at the repository's top level; an installed
wheel has them inside it.
"""
from __future__ import annotations

from pathlib import Path as _Path
from typing import Any as _Any

__version__ = "0.1.0"

_here = _Path(__file__).resolve().parent
if not (_here / "runtime").is_dir() and (_here.parent / "runtime" / "__init__.py").is_file():
    __path__.append(str(_here.parent))  # noqa: F821 - a source checkout: agent/, runtime/, … beside this folder

# public name → the module that defines it (imported on first access)
_LAZY = {"run_scenario": "bridgeact.api", "plan": "bridgeact.api", "RunResult": "bridgeact.api",
         "PlanResult": "bridgeact.api", "generate": "bridgeact.api", "GeneratedScene": "bridgeact.api"}
__all__ = ["__version__", *_LAZY]


def __getattr__(name: str) -> _Any:
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'bridgeact' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
