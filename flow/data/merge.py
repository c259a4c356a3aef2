"""`bridgeact data merge`: one dataset view over several built datasets (no copying).

Each input is a `data build` output (shards + manifest.json). The merged
manifest lists the inputs' shards by relative path and offsets their split
indices, so the by-instance train/val/test split of every input is kept. Used
to grow a training set chunk by chunk (record → build → merge) while recording
continues.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Sequence


def read_manifest(d: str | os.PathLike) -> dict[str, Any]:
    """A built dataset's manifest.json, or FileNotFoundError naming the folder."""
    mf = Path(d) / "manifest.json"
    if not mf.is_file():
        raise FileNotFoundError(f"{d}: no manifest.json (is it a `bridgeact data build` output?)")
    return json.loads(mf.read_text())


def merge_datasets(inputs: Sequence[str | os.PathLike], out: str | os.PathLike) -> dict[str, Any]:
    """→ the merged manifest (also written to OUT/manifest.json)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    shards: list[str] = []
    split: dict[str, list[int]] = {"train": [], "val": [], "test": []}
    ops: dict[str, int] = {}
    cams: dict[str, int] = {}
    n, horizon, parts = 0, None, []
    for d in inputs:
        d = Path(d)
        m = read_manifest(d)
        if horizon is not None and int(m["horizon"]) != horizon:
            raise ValueError(f"{d}: horizon {m['horizon']} differs from the other inputs' {horizon}")
        horizon = int(m["horizon"])
        rel = os.path.relpath(d.resolve(), out.resolve())
        shards += [str(Path(rel) / s) for s in m["shards"]]
        for k, idx in m["split"].items():
            split.setdefault(k, []).extend(int(i) + n for i in idx)
        b = m.get("build", {})
        for k, v in b.get("ops", {}).items():
            ops[k] = ops.get(k, 0) + int(v)
        for k, v in b.get("cameras", {}).items():
            cams[k] = cams.get(k, 0) + int(v)
        parts.append({"dir": str(d), "n": int(m["n"]), "episodes": b.get("episodes"), "wall_s": b.get("wall_s")})
        n += int(m["n"])
    if not parts:
        raise ValueError("`data merge` needs at least one input dataset")
    manifest = {"shards": shards, "split": split, "n": n, "horizon": horizon,
                "build": {"n": n, "ops": ops, "cameras": cams, "split": {k: len(v) for k, v in split.items()},
                          "merged_from": parts}}
    (out / "manifest.json").write_text(json.dumps(manifest))
    return manifest
