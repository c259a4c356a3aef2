"""Import pybullet without its C-level build banner on stdout."""
from __future__ import annotations

import os
import sys

if os.environ.get("BRIDGEACT_VERBOSE"):
    import pybullet as p
else:
    sys.stdout.flush()
    _saved, _null = os.dup(1), os.open(os.devnull, os.O_WRONLY)
    os.dup2(_null, 1)
    try:
        import pybullet as p
    finally:
        os.dup2(_saved, 1)
        os.close(_saved)
        os.close(_null)
import pybullet_data

__all__ = ["p", "pybullet_data"]
