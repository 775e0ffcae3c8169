#!/usr/bin/env bash
# The standing MetaDrive transfer check (issue 10): drive policy bundles and constant actions in our simulator
# and in MetaDrive 0.4.3 ScenarioEnv on the real files, replay our action sequences open loop in MetaDrive, and
# write the per-scenario and aggregate agreement to benchmarks/results/transfer.json.
#
#   bash benchmarks/metadrive/transfer_check.sh [BUNDLE ...]     # default: results/experts/e1 results/experts/e2
#   OUT=path.json DATA="dir1 dir2" CONSTS="0,0.5 0.05,0.3" bash benchmarks/metadrive/transfer_check.sh ...
#
# Needs the project venv (make setup) and the MetaDrive venv (bash benchmarks/metadrive/setup.sh); about
# 5-10 minutes on a 2-core machine. Nothing is written outside the work folder and OUT.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
source "$HERE/venvs.sh" transfer_check
SHARED="${ALIGNADV_SCENARIONET_DIR:-$ROOT/../shared/data/scenarionet}"
DATA="${DATA:-$SHARED/waymo $SHARED/nuscenes}"
CONSTS="${CONSTS:-0,0.5 0.05,0.3}"
OUT="${OUT:-$ROOT/benchmarks/results/transfer.json}"
if [ "$#" -eq 0 ]; then set -- "$ROOT/results/experts/e1" "$ROOT/results/experts/e2"; fi
WORK="${WORK:-$(mktemp -d -t alignadv_transfer_XXXX)}"
DATA_ARGS=(); for d in $DATA; do DATA_ARGS+=(--data "$d"); done
CONST_ARGS=(); for c in $CONSTS; do CONST_ARGS+=(--const "$c"); done
cd "$ROOT"
names="$("$PY" -m benchmarks.metadrive.transfer_ours export "$@" --work "$WORK")"
"$PY" -m benchmarks.metadrive.transfer_ours run --work "$WORK" "${DATA_ARGS[@]}" "${CONST_ARGS[@]}" ${OURS_FLAGS:-}
SDL_VIDEODRIVER=dummy "$MD" "$HERE/transfer_md.py" --work "$WORK" "${DATA_ARGS[@]}" --policies "$names" "${CONST_ARGS[@]}"
SDL_VIDEODRIVER=dummy "$MD" "$HERE/vehicle_probe.py" sequences "$WORK/sequences.json" "$WORK/replay.json.gz" 2>/dev/null
"$PY" -m benchmarks.metadrive.transfer_ours compare --work "$WORK" --out "$OUT" --replay "$WORK/replay.json.gz"
echo "transfer_check: $OUT (work folder $WORK)"
