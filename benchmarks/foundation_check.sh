#!/usr/bin/env bash
# Issue-2 check: each scenario × 10 seeds through `bridgeact run` with a Rerun trace,
# `rerun rrd verify` on every recording, and a /bt entity check. Usage:
#   bash benchmarks/foundation_check.sh [OUTDIR]
set -u
cd "$(dirname "$0")/.."
OUT=${1:-out/foundation}
mkdir -p "$OUT"
BIN=.venv/bin
for scn in pickup_cup place_cup_on_plate; do
  ok=0; verified=0
  for seed in $(seq 0 9); do
    if $BIN/bridgeact run scenarios/$scn.yaml --seed $seed --grounder oracle --flow keypoint \
        --rerun "$OUT/$scn-$seed.rrd" --json "$OUT/$scn-$seed.json" >/dev/null 2>&1; then ok=$((ok+1)); fi
    if $BIN/rerun rrd verify "$OUT/$scn-$seed.rrd" >/dev/null 2>&1 && \
       $BIN/python -c "import sys; from runtime.trace import entity_paths; sys.exit(0 if any(e.startswith('/bt/') for e in entity_paths('$OUT/$scn-$seed.rrd')) else 1)"; then
      verified=$((verified+1)); fi
  done
  echo "$scn: success $ok/10, rrd verified with /bt entities $verified/10"
done
