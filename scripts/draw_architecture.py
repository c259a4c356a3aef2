"""Draw docs/img/architecture.png: the layers of the `bridgeact` namespace, each box a package, arrows
pointing down the import order (a layer imports only the layers below it; tests/test_layers.py checks it).

    python scripts/draw_architecture.py [--out docs/img/architecture.png]

Needs matplotlib (the `docs` extra).
"""
from __future__ import annotations

import argparse
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# (row from the top, column offset, width, package, folder, what it holds), rows drawn top to bottom
LAYERS = [
    (0, 0.0, 1.0, "bridgeact (API)", "bridgeact/*.py", "the Python API: run_scenario, plan (bridgeact/api.py)"),
    (1, 0.0, 1.0, "bridgeact.runtime", "runtime/", "CLI and run configuration, executor, pybullet world, Franka, Ruckig control, cameras, faults, predicates,\n"
                                                   "regress, Rerun trace, data record, Gymnasium env: the only layer that imports pybullet, ruckig, rerun"),
    (2, 0.0, 1.0, "bridgeact.agent", "agent/", "planners (SmolLM2 + LoRA + op head, rules, hf:, openai:): instruction → plan;\n"
                                               "plan validation and canonical form"),
    (3, 0.0, 1.0, "bridgeact.skills", "skills/", "the op registry and one plugin per op (skills/ops/), py-trees behaviours, the closed loop,\n"
                                                 "grasps, pre-contact, constraints on the flow's waypoints"),
    (4, 0.0, 0.485, "bridgeact.grounding", "grounding/", "RGB-D frame + phrase → verified 3D region\n(rgbd, learned: camera only; oracle: privileged)"),
    (4, 0.515, 0.485, "bridgeact.flow", "flow/", "3D point-flow predictors (diffusion, keypoint,\nper op), training, data engine build"),
    (5, 0.0, 1.0, "bridgeact.geometry", "bridgeact/geometry/", "shapes, articulation (hinges), hang (ring and peg), rigid (Kabsch, SE(3))"),
    (6, 0.0, 1.0, "bridgeact.spec", "bridgeact/spec/", "the shared vocabulary: scenario and plan types, op specs, object catalogue, run defaults, the registry type"),
]
COLOURS = ["#f2e6d9", "#dbe8f5", "#e3f0dc", "#f7e3e3", "#eee3f5", "#eee3f5", "#fff4cc", "#e8e8e8"]


def draw(out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import FancyArrowPatch, FancyBboxPatch

    row_h, gap, left, width = 1.0, 0.42, 0.5, 9.0
    n_rows = max(r for r, *_ in LAYERS) + 1
    height = n_rows * row_h + (n_rows - 1) * gap
    fig, ax = plt.subplots(figsize=(10, 0.95 * height + 0.9), dpi=130)
    ax.set_xlim(0, left * 2 + width)
    ax.set_ylim(-0.95, height + 0.35)
    ax.axis("off")
    boxes: dict[int, list[tuple[float, float, float]]] = {}
    for k, (row, x0, w, name, folder, what) in enumerate(LAYERS):
        y = height - (row + 1) * row_h - row * gap
        x = left + x0 * width
        ax.add_patch(FancyBboxPatch((x, y), w * width, row_h, boxstyle="round,pad=0.02,rounding_size=0.08",
                                    facecolor=COLOURS[k], edgecolor="#555555", linewidth=1.0))
        ax.text(x + 0.15, y + row_h - 0.2, name, fontsize=11.5, fontweight="bold", va="top", family="monospace")
        ax.text(x + w * width - 0.15, y + row_h - 0.2, folder, fontsize=9, va="top", ha="right", color="#555555",
                family="monospace")
        ax.text(x + 0.15, y + row_h - 0.5, what, fontsize=8.6, va="top", linespacing=1.25)
        boxes.setdefault(row, []).append((x + w * width / 2, y, y + row_h))
    for row in range(n_rows - 1):  # every box imports the row below it: arrows point down
        for cx, bottom, _ in boxes[row]:
            for nx, _, top in boxes[row + 1]:
                ax.add_patch(FancyArrowPatch((cx, bottom - 0.02), (nx, top + 0.04), arrowstyle="-|>",
                                             mutation_scale=14, linewidth=1.2, color="#444444"))
    ax.text(left, -0.3, "An arrow: the layer above imports the one below, never the other way (tests/test_layers.py);\n"
            "grounding and flow, side by side, do not import each other.", fontsize=8.6, color="#333333", va="top")
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, bbox_inches="tight", facecolor="white")
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "img" / "architecture.png"))
    print(draw(Path(ap.parse_args(argv).out)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
