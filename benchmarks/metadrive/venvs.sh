# Sourced by the MetaDrive checks (transfer_check.sh, variant_check.sh): ROOT, the project venv's python PY and
# the MetaDrive venv's MD (METADRIVE_VENV overrides it), each checked with one line naming the script ($1).
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
PY="$ROOT/.venv/bin/python"
MD="${METADRIVE_VENV:-$ROOT/benchmarks/.venv-metadrive}/bin/python"
[ -x "$PY" ] || { echo "$1: no project venv at $PY (run make setup)" >&2; exit 2; }
[ -x "$MD" ] || { echo "$1: no MetaDrive venv at $MD (run bash benchmarks/metadrive/setup.sh)" >&2; exit 2; }
