#!/usr/bin/env bash
# End-to-end check that our ScenarioNet exporter writes files MetaDrive 0.4.3 replays like the originals.
#
#   bash benchmarks/metadrive/export_check.sh [DATA_ROOT]   (default: ../shared/data/scenarionet)
#
# 1. alignadv data import   the real files (DATA_ROOT/waymo + DATA_ROOT/nuscenes) -> tmp dataset
# 2. alignadv data export --scenarionet                    tmp dataset -> tmp folder of sd_*.pkl
# 3. replay_check.py on the exported folder (replay + const), with NO --split-size: the exporter
#    must write length/width/height itself
# 4. replay_check.py on the original files (replay + const, --split-size for layout C)
#    All runs use --isolate (each scenario alone, seed 0): in ScenarioEnv the ego's max engine and brake
#    forces are sampled from the episode seed, which is the scenario's index in the dataset, so const-mode
#    verdicts would otherwise depend on the export's file order and on which other files it holds.
# 5. the same for a windowed import (--window, 91-frame windows): load-and-run only
# 6. compare.py export-report: every exported file loads and runs, and its verdicts equal the
#    original's -> benchmarks/results/metadrive_export_check.json
#
# Needs the project venv (.venv, `make setup`) and the MetaDrive venv (benchmarks/metadrive/setup.sh).
# Override ALIGNADV=..., METADRIVE_PY=..., KEEP=1 (keep the tmp folders), OUT=... (report path),
# WINDOWS=0 (skip the windowed part).
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
DATA="$(cd "${1:-$ROOT/../shared/data/scenarionet}" && pwd)"
ALIGNADV="${ALIGNADV:-$ROOT/.venv/bin/alignadv}"
PY="${METADRIVE_PY:-$ROOT/benchmarks/.venv-metadrive/bin/python}"
OUT="${OUT:-$ROOT/benchmarks/results/metadrive_export_check.json}"
[ -x "$ALIGNADV" ] || { echo "export_check: $ALIGNADV missing (make setup)" >&2; exit 2; }
[ -x "$PY" ] || { echo "export_check: $PY missing (bash benchmarks/metadrive/setup.sh)" >&2; exit 2; }

WORK="$(mktemp -d -t md_export_check.XXXXXX)"
if [ "${KEEP:-0}" = 1 ]; then echo "export_check: keeping $WORK"; else trap 'rm -rf "$WORK"' EXIT; fi
mkdir -p "$WORK/src"
# Import both sources as one tmp dataset (symlinks: the real files are never copied).
for f in "$DATA"/waymo/*.pkl "$DATA"/nuscenes/*.pkl; do ln -s "$f" "$WORK/src/$(basename "$f")"; done

IMPORT=("$ALIGNADV" data import --scenarionet "$WORK/src" --out "$WORK/dataset")
EXPORT=("$ALIGNADV" data export --scenarionet --out "$WORK/exported" "$WORK/dataset")
start=$(date +%s)
echo "+ ${IMPORT[*]}"
"${IMPORT[@]}" 2>&1 | tee "$WORK/import.log"
echo "+ ${EXPORT[*]}"
"${EXPORT[@]}" 2>&1 | tee "$WORK/export.log"
echo "export_check: import + export took $(( $(date +%s) - start )) s"

"$PY" "$HERE/replay_check.py" --data "$WORK/exported" --mode both --isolate --out "$WORK/exported.json"

# Windowed import (91-frame windows): these have no original counterpart, so they are only checked
# to load and run (WINDOWS=0 skips this part).
WIN_ARGS=()
if [ "${WINDOWS:-1}" = 1 ]; then
  IMPORT_W=("$ALIGNADV" data import --scenarionet "$WORK/src" --window --out "$WORK/dataset_w")
  EXPORT_W=("$ALIGNADV" data export --scenarionet --out "$WORK/exported_w" "$WORK/dataset_w")
  echo "+ ${IMPORT_W[*]}"; "${IMPORT_W[@]}" 2>&1 | tee "$WORK/import_w.log"
  echo "+ ${EXPORT_W[*]}"; "${EXPORT_W[@]}" 2>&1 | tee "$WORK/export_w.log"
  "$PY" "$HERE/replay_check.py" --data "$WORK/exported_w" --mode both --isolate --out "$WORK/exported_w.json"
  WIN_ARGS=(--windowed "$WORK/exported_w.json" --command "${IMPORT_W[*]//$WORK/\$TMP}"
            --command "${EXPORT_W[*]//$WORK/\$TMP}" --log "$WORK/import_w.log" --log "$WORK/export_w.log")
fi
"$PY" "$HERE/replay_check.py" --data "$DATA/waymo" --data "$DATA/nuscenes" --split-size --mode both --isolate \
  --out "$WORK/original.json"
"$PY" "$HERE/compare.py" export-report "$WORK/original.json" "$WORK/exported.json" --out "$OUT" \
  --command "${IMPORT[*]//$WORK/\$TMP}" --command "${EXPORT[*]//$WORK/\$TMP}" \
  --log "$WORK/import.log" --log "$WORK/export.log" "${WIN_ARGS[@]}"
