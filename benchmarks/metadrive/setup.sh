#!/usr/bin/env bash
# Create the MetaDrive 0.4.3 reference venv at benchmarks/.venv-metadrive (gitignored).
#
#   bash benchmarks/metadrive/setup.sh            # pinned install from requirements-lock.txt
#   bash benchmarks/metadrive/setup.sh --unpinned # let pip resolve metadrive-simulator==0.4.3's deps
#   bash benchmarks/metadrive/setup.sh --force    # delete and recreate the venv
#   SMOKE_DATA=/path/to/pkl_dir bash benchmarks/metadrive/setup.sh   # also run a 1-scenario smoke test
#
# Separate from the project's .venv, which it never touches. MetaDrive is only a reference for
# benchmarks and fidelity checks, never a dependency of the alignadv package.
# Offline-safe: MetaDrive's asset archive (a GitHub release download) is NOT fetched; nothing
# here or in replay_check.py needs it (use_render=False). Only PyPI is used, via pip.
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
VENV="${METADRIVE_VENV:-$ROOT/benchmarks/.venv-metadrive}"
PYTHON="${PYTHON:-python3.11}"
MODE=pinned
FORCE=0
for arg in "$@"; do
  case "$arg" in
    --unpinned) MODE=unpinned ;;
    --force) FORCE=1 ;;
    -h|--help) sed -n '2,12p' "${BASH_SOURCE[0]}"; exit 0 ;;
    *) echo "setup.sh: unknown argument $arg" >&2; exit 2 ;;
  esac
done

case "$(cd "$(dirname "$VENV")" 2>/dev/null && pwd)/$(basename "$VENV")" in
  "$ROOT/.venv"|"$ROOT/.venv/"*) echo "setup.sh: refusing to use the project venv $ROOT/.venv" >&2; exit 2 ;;
esac

if ! command -v "$PYTHON" >/dev/null 2>&1; then
  echo "setup.sh: $PYTHON not found (metadrive-simulator 0.4.3 needs Python 3.11 or older; set PYTHON=...)" >&2
  exit 2
fi
PYVER="$("$PYTHON" -c 'import sys; print("%d.%d" % sys.version_info[:2])')"
if [ "$PYVER" != "3.11" ]; then
  echo "setup.sh: $PYTHON is Python $PYVER; this venv is pinned for 3.11 (metadrive 0.4.3 requires <3.12)" >&2
  exit 2
fi

check() {
  "$VENV/bin/python" - <<'PY'
import importlib.metadata as md
v = md.version("metadrive-simulator")
assert v == "0.4.3", v
print("metadrive-simulator", v, "| panda3d", md.version("panda3d"), "| numpy", md.version("numpy"),
      "| gymnasium", md.version("gymnasium"))
PY
}

if [ -x "$VENV/bin/python" ] && [ "$FORCE" = 0 ] && check 2>/dev/null; then
  echo "setup.sh: $VENV already set up (use --force to recreate)"
  exit 0
fi

start=$(date +%s)
rm -rf "$VENV"
"$PYTHON" -m venv "$VENV"
# The venv's own pip (from ensurepip) is used as is; it reads the lock fine.
if [ "$MODE" = pinned ]; then
  "$VENV/bin/python" -m pip install --quiet -r "$HERE/requirements-lock.txt"
else
  "$VENV/bin/python" -m pip install --quiet "metadrive-simulator==0.4.3"
fi
check
# Import smoke test, headless, with the asset pull disabled exactly as replay_check.py does it.
SDL_VIDEODRIVER=dummy SDL_AUDIODRIVER=dummy "$VENV/bin/python" -c "
import sys; sys.path.insert(0, '$HERE')
import replay_check as rc
info = rc.patch_metadrive()
from metadrive.envs.scenario_env import ScenarioEnv
print('import ok; MetaDrive assets folder present:', info['metadrive_assets_present'])
"
if [ -n "${SMOKE_DATA:-}" ]; then
  tmp="$(mktemp -d)"
  "$VENV/bin/python" "$HERE/replay_check.py" --data "$SMOKE_DATA" --out "$tmp/smoke.json" --split-size
  rm -rf "$tmp"
fi
echo "setup.sh: done in $(( $(date +%s) - start )) s -> $VENV"
