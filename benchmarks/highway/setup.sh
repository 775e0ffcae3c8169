#!/usr/bin/env bash
# Create the highway-env reference venv at benchmarks/.venv-highway (gitignored).
#
#   bash benchmarks/highway/setup.sh           # pip install highway-env (pygame-ce pulled in by it)
#   bash benchmarks/highway/setup.sh --force   # delete and recreate the venv
#
# Separate from the project's .venv and from benchmarks/.venv-metadrive: highway-env needs
# pygame-ce, which conflicts with MetaDrive's pygame. highway-env is only the second throughput
# peer of benchmarks/bench_sim.py, never a dependency of the alignadv package. Only PyPI is used.
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
VENV="${HIGHWAY_VENV:-$ROOT/benchmarks/.venv-highway}"
PYTHON="${PYTHON:-python3.11}"
FORCE=0
for arg in "$@"; do
  case "$arg" in
    --force) FORCE=1 ;;
    -h|--help) sed -n '2,9p' "${BASH_SOURCE[0]}"; exit 0 ;;
    *) echo "setup.sh: unknown argument $arg" >&2; exit 2 ;;
  esac
done
case "$(cd "$(dirname "$VENV")" 2>/dev/null && pwd)/$(basename "$VENV")" in
  "$ROOT/.venv"|"$ROOT/.venv/"*) echo "setup.sh: refusing to use the project venv $ROOT/.venv" >&2; exit 2 ;;
esac
command -v "$PYTHON" >/dev/null 2>&1 || { echo "setup.sh: $PYTHON not found (set PYTHON=...)" >&2; exit 2; }

check() {
  SDL_VIDEODRIVER=dummy SDL_AUDIODRIVER=dummy "$VENV/bin/python" -c "
import importlib.metadata as md, gymnasium, highway_env
print('highway-env', md.version('highway-env'), '| gymnasium', md.version('gymnasium'), '| pygame-ce', md.version('pygame-ce'))
"
}

if [ -x "$VENV/bin/python" ] && [ "$FORCE" = 0 ] && check 2>/dev/null; then
  echo "setup.sh: $VENV already set up (use --force to recreate)"
  exit 0
fi
start=$(date +%s)
rm -rf "$VENV"
"$PYTHON" -m venv "$VENV"
"$VENV/bin/python" -m pip install --quiet highway-env
check
echo "setup.sh: done in $(( $(date +%s) - start )) s -> $VENV"
