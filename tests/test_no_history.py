"""Names, code and docs say what things are, not how they got there: no "session N" or "stage N" outside
CHANGELOG.md (the project's story is told there once)."""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PATTERN = r"\b(session|stage)[ _-]?[0-9]+"


def test_no_session_or_stage_numbers_outside_the_changelog():
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    out = subprocess.run(["git", "grep", "-ciE", PATTERN, "--", ".", ":!CHANGELOG.md"], cwd=ROOT,
                         capture_output=True, text=True)
    assert out.returncode in (0, 1), out.stderr
    assert out.stdout == "", f"history in names, code or docs (move it to CHANGELOG.md):\n{out.stdout}"


def test_the_pattern_catches_what_it_should():
    import re

    rx = re.compile(PATTERN, re.I)
    hits = [w + n for w, n in (("stage", "25_guided"), ("session", " 17"), ("Stage", "-10"), ("stage", " 5"))]
    assert all(rx.search(t) for t in hits)  # built from parts, so this file does not match itself
    assert not any(rx.search(t) for t in ("stage_widths", "three stages", "set-abstraction stages 1"))
