#!/usr/bin/env bash
# Do exported adversarial variants replay in MetaDrive as in our generator? (issue 14)
#
#   bash benchmarks/metadrive/variant_check.sh [MODEL]     # default: results/generation/finetuned/finetuned.pt
#
# 1. alignadv generate on the test split of the default set (solvable mode) --export-scenarionet -> tmp folder
# 2. replay_check.py --mode replay on it in MetaDrive 0.4.3 (ReplayEgoCarPolicy: the SDC replays its log)
# 3. variant_check.py compare: every exported file must load and run; MetaDrive's crash verdict of the
#    log-replayed SDC against ours (the SDC's logged boxes vs the adversary's new track, every frame)
#    -> benchmarks/results/metadrive_variant_check.json (OUT=...)
# Needs the project venv (make setup) and the MetaDrive venv (bash benchmarks/metadrive/setup.sh).
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
source "$HERE/venvs.sh" variant_check
MODEL="${1:-$ROOT/results/generation/finetuned/finetuned.pt}"
OUT="${OUT:-$ROOT/benchmarks/results/metadrive_variant_check.json}"
WORK="$(mktemp -d -t alignadv_variants_XXXX)"
trap 'rm -rf "$WORK"' EXIT
cd "$ROOT"
"$ROOT/.venv/bin/alignadv" data synth --n 480 --seed 0 --out "$WORK/synth" --json > /dev/null
"$ROOT/.venv/bin/alignadv" generate "$WORK/synth" --split test --mode solvable --model "$MODEL" \
  --export-scenarionet "$WORK/export" --out "$WORK/gen" --json > "$WORK/generation.json"
SDL_VIDEODRIVER=dummy "$MD" "$HERE/replay_check.py" --data "$WORK/export" --mode replay --out "$WORK/md.json"
"$PY" "$HERE/variant_check.py" "$WORK/generation.json" "$WORK/export" "$WORK/md.json" --out "$OUT"
echo "variant_check: $OUT"
