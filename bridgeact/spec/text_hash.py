"""Signed feature hashing of a phrase's words: the weight-free text embedding that tests and tiny configs
use in place of MiniLM (flow's `hash` instruction encoder, grounding's `hash` phrase encoder).

Lower-cased word unigrams and bigrams, each hashed (BLAKE2b, 8 bytes) to one of `dim` slots with a sign;
the vector is not normalised (the callers L2-normalise). Pure Python, deterministic across runs and hosts.
"""
from __future__ import annotations

import hashlib
import re


def hashed_bag(text: str, dim: int) -> list[float]:
    """(dim,) the signed counts of `text`'s hashed unigrams and bigrams."""
    if dim <= 0:
        raise ValueError(f"`dim` must be > 0, got {dim}")
    out = [0.0] * dim
    words = re.findall(r"[a-z0-9]+", text.lower())
    for tok in words + [a + "_" + b for a, b in zip(words, words[1:])]:
        h = int.from_bytes(hashlib.blake2b(tok.encode(), digest_size=8).digest(), "little")
        out[h % dim] += 1.0 if (h >> 32) & 1 else -1.0
    return out
