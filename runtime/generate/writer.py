"""Writing generated scenes: the YAML text (one deterministic layout, objects and steps one per line
in flow style, as the shipped scenarios are written) and the all-or-nothing write of a folder.

`write_all(files, out)` writes every file into a fresh temporary folder beside `out` first and only
then moves them into `out` (renaming the whole folder when `out` does not exist yet), so a failure
leaves nothing half-written.
"""
from __future__ import annotations

import json
import math
import os
import re
import shutil
import tempfile
from pathlib import Path
from typing import Any, Sequence

_PLAIN = re.compile(r"^[a-z][a-z0-9_]*(\.contents)?$")
_YAML11_WORDS = {"y", "n", "yes", "no", "on", "off", "true", "false", "null"}
TOP_FLOW = ("limits",)  # top-level keys written on one line
LIST_ITEMS = ("objects", "steps", "success")  # lists written one flow item per line


def scalar(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"cannot write the non-finite number {v!r}")
        text = repr(v)
        if "e" in text or "E" in text:  # PyYAML reads 1e-05 as text: write it out
            text = f"{v:.8f}".rstrip("0")
            text += "0" if text.endswith(".") else ""
        return text
    s = str(v)
    if _PLAIN.match(s) and s not in _YAML11_WORDS:
        return s
    return json.dumps(s)  # a JSON string is a valid YAML double-quoted scalar


def flow(v: Any) -> str:
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {flow(x)}" for k, x in v.items()) + "}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(flow(x) for x in v) + "]"
    return scalar(v)


def dumps(doc: dict[str, Any]) -> str:
    """A scenario document (nested dicts, lists, numbers, text) → YAML text."""
    lines: list[str] = []

    def block(d: dict[str, Any], indent: str) -> None:
        for k, v in d.items():
            if isinstance(v, list) and k in LIST_ITEMS:
                lines.append(f"{indent}{k}:")
                lines.extend(f"{indent}  - {flow(x)}" for x in v)
            elif isinstance(v, dict) and (indent or k not in TOP_FLOW):
                if indent:
                    lines.append(f"{indent}{k}: {flow(v)}")
                else:
                    lines.append(f"{k}:")
                    block(v, indent + "  ")
            else:
                lines.append(f"{indent}{k}: {flow(v)}")

    block(doc, "")
    return "\n".join(lines) + "\n"


class WriteError(OSError):
    pass


def write_all(files: Sequence[tuple[str, str]], out: str | Path) -> list[Path]:
    """Write (name, text) files into `out` all at once; returns the paths written."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise WriteError(f"{out} is a file, not a folder")
    parent = out.parent if str(out.parent) else Path(".")
    try:
        parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=parent))
    except OSError as e:
        raise WriteError(f"cannot create a folder in {parent}: {e.strerror or e}") from None
    try:
        for name, text in files:
            (tmp / name).write_text(text, encoding="utf-8")
        if not out.exists():
            os.replace(tmp, out)
            return [out / n for n, _ in files]
        for name, _ in files:
            os.replace(tmp / name, out / name)
        return [out / n for n, _ in files]
    except OSError as e:
        raise WriteError(f"cannot write into {out}: {e.strerror or e}") from None
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
