#!/usr/bin/env bash
# Grow the flow training set chunk by chunk: record → build → merge, until the
# merged set has TARGET clips or the file STOP exists. Every chunk is a complete
# dataset of its own, so the merged set (OUT/all) is usable at any time.
#   [EXTRA="data/dataset ..."] nice -n 5 bash scripts/grow_dataset.sh data/grow 20000 [first_seed] [jobs]
# EXTRA: other built datasets merged in (and counted toward TARGET).
# OPS: comma list of ops to record (default all); PER_OP demonstrations of each per chunk.
set -euo pipefail
OUT=${1:-data/grow}; TARGET=${2:-20000}; SEED=${3:-200}; JOBS=${4:-1}
OPS=${OPS:-all}; PER_OP=${PER_OP:-2}; VIEWS=${VIEWS:-3}; W=${W:-256}; H=${H:-192}
BIN="$(dirname "$0")/../.venv/bin/bridgeact"
mkdir -p "$OUT"
log() { echo "[$(date +%T)] $*" | tee -a "$OUT/grow.log"; }
while :; do
  [ -e "$OUT/STOP" ] && { log "STOP file: done"; break; }
  if [ ! -f "$OUT/ds_$SEED/manifest.json" ]; then
    t0=$(date +%s)
    "$BIN" data record --ops "$OPS" --episodes "$PER_OP" --seed "$SEED" --views "$VIEWS" --width "$W" --height "$H" \
      --jobs "$JOBS" --out "$OUT/ep_$SEED" --quiet > "$OUT/record_$SEED.json"
    t1=$(date +%s)
    "$BIN" data build "$OUT/ep_$SEED" --out "$OUT/ds_$SEED" --jobs "$JOBS" --quiet > "$OUT/build_$SEED.json"
    t2=$(date +%s)
    log "chunk $SEED: record $((t1 - t0)) s, build $((t2 - t1)) s, $(python3 -c "import json;print(json.load(open('$OUT/ds_$SEED/manifest.json'))['n'])") clips"
  fi
  # several loops may run side by side: one merges at a time (flock), builds in progress are skipped
  n=$(flock "$OUT/.merge.lock" bash -c '
    OUT=$1; BIN=$2; shift 2
    built=$(for d in "$OUT"/ds_*/; do [ -f "$d/manifest.json" ] && echo "$d"; done | sort)
    "$BIN" data merge $built "$@" --out "$OUT/all.tmp" > "$OUT/merge.json" || exit 1
    rm -rf "$OUT/all" && mv "$OUT/all.tmp" "$OUT/all"
    python3 -c "import json,sys;print(json.load(open(sys.argv[1]))[\"n\"])" "$OUT/all/manifest.json"
  ' _ "$OUT" "$BIN" ${EXTRA:-})
  log "merged: $n clips"
  [ "$n" -ge "$TARGET" ] && { log "target $TARGET reached"; break; }
  SEED=$((SEED + 1))
done
