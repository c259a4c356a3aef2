"""`bridgeact generate --ops all|multi|OP[,OP…] --count N --seed S --split train|test --out DIR`.

Writes N scenario YAMLs per op (all: the ten ops; multi: composed tasks) into DIR, all at once.
Bad input exits 2 with one paragraph naming the option and the fix; nothing is written then.
"""
from __future__ import annotations

import argparse
import sys
import time
from typing import Sequence

from bridgeact.runtime.generate import ranges
from bridgeact.runtime.generate.generator import GROUPS, OPS_ALL, GenerateError, generate, parse_ops
from bridgeact.runtime.generate.writer import WriteError, write_all


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse's own errors: one paragraph, exit 2
        self.exit(2, f"bridgeact generate: {message}. Run `bridgeact generate --help` for the options.\n")


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="bridgeact generate", description="Write generated scenario YAMLs (docs/generator.md).")
    ap.add_argument("--ops", required=True, help=f"all (the ten ops: {', '.join(OPS_ALL)}), multi (2-4-step tasks "
                    "given as an instruction only), or a comma list of those names")
    ap.add_argument("--count", required=True, type=int, help="scenes per op (1 or more)")
    ap.add_argument("--seed", required=True, type=int, help="seed (0 or more); the same arguments write the same files")
    ap.add_argument("--split", required=True, help="train or test: disjoint sizes, colours and layouts by construction")
    ap.add_argument("--out", required=True, help="folder to write into (made if missing; same-named files replaced)")
    ap.add_argument("--quiet", action="store_true", help="print nothing on success")
    return ap


def _bad(option: str, problem: str, fix: str) -> int:
    print(f"bridgeact generate: {option}: {problem}. {fix}", file=sys.stderr)
    return 2


def main(argv: Sequence[str] | None = None) -> int:
    a = build_parser().parse_args(list(argv) if argv is not None else None)
    try:
        groups = parse_ops(a.ops)
    except ValueError as e:
        return _bad("--ops", str(e), f"Write all, multi, or a comma list of: {', '.join(GROUPS)}.")
    if a.count < 1:
        return _bad("--count", f"must be 1 or more, got {a.count}", "Pass e.g. --count 20.")
    if a.seed < 0:
        return _bad("--seed", f"must be 0 or more, got {a.seed}", "Pass e.g. --seed 0.")
    if a.split not in ranges.SPLITS:
        return _bad("--split", f"{a.split!r} is not a split", "Pass --split train or --split test.")
    t0 = time.perf_counter()
    try:
        files = generate(groups, a.count, a.seed, a.split)
    except GenerateError as e:
        return _bad("--ops", str(e), "Report this: a template could not be satisfied.")
    try:
        paths = write_all([(g.file, g.text) for g in files], a.out)
    except WriteError as e:
        return _bad("--out", str(e), "Pass a folder you can write to, e.g. --out /tmp/generated.")
    if not a.quiet:
        print(f"bridgeact generate: wrote {len(paths)} scenarios ({', '.join(groups)}; {a.count} each, {a.split} "
              f"split, seed {a.seed}) to {a.out} in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
