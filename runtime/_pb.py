"""pybullet import and a guard that keeps its C-level chatter off the terminal.

pybullet prints its build banner, EGL device choice and renderer vendor
straight to file descriptors 1/2; `quiet()` points both at /dev/null for the
duration (set BRIDGEACT_VERBOSE=1 to see them).
"""
from __future__ import annotations

import contextlib
import os
import sys
from typing import Iterator


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    if os.environ.get("BRIDGEACT_VERBOSE"):
        yield
        return
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, null):
            os.close(fd)


with quiet():
    import pybullet as p
import pybullet_data

__all__ = ["p", "pybullet_data", "quiet"]
