#!/usr/bin/env bash
# Reproduce shared/reference/METADRIVE_SCENARIOENV.md on the real ScenarioNet files.
#
#   bash benchmarks/metadrive/run_reference.sh [DATA_ROOT]     (default: ../shared/data/scenarionet)
#
# Writes to benchmarks/results/:
#   metadrive_replay_real.json          waymo + nuscenes, --split-size, replay and const [0, 0.5],
#                                       with "reference_comparison" (compare.py reference --write)
#   metadrive_replay_real_unsplit.json  the same files unmodified, replay only (layout C fails)
#   metadrive_throughput_real.json      random actions, 3 passes over each folder (steps/s)
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
DATA="$(cd "${1:-$ROOT/../shared/data/scenarionet}" && pwd)"
PY="${METADRIVE_PY:-$ROOT/benchmarks/.venv-metadrive/bin/python}"
OUT="$ROOT/benchmarks/results"
[ -x "$PY" ] || { echo "run bash benchmarks/metadrive/setup.sh first ($PY missing)" >&2; exit 2; }
mkdir -p "$OUT"
"$PY" "$HERE/replay_check.py" --data "$DATA/waymo" --data "$DATA/nuscenes" --split-size --mode both \
  --out "$OUT/metadrive_replay_real.json"
"$PY" "$HERE/compare.py" reference "$OUT/metadrive_replay_real.json" --write
"$PY" "$HERE/replay_check.py" --data "$DATA/waymo" --data "$DATA/nuscenes" --mode replay \
  --out "$OUT/metadrive_replay_real_unsplit.json"
"$PY" "$HERE/replay_check.py" --data "$DATA/waymo" --data "$DATA/nuscenes" --split-size --mode random \
  --repeat 3 --seed 0 --out "$OUT/metadrive_throughput_real.json"
