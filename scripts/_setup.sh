# Shared set-up for ./scripts/test and ./scripts/demo (sourced, not run).
# Creates .venv at the repository root when missing and installs the package with the
# requested extras. Idempotent: a stamp file records what was installed, so a second run
# only checks the stamp.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
PY="$VENV/bin/python"

uasfault_setup() {
    local extras="$1"
    if [ ! -x "$PY" ]; then
        echo "[setup] creating $VENV"
        python3 -m venv "$VENV"
    fi
    local want
    want="$(cat "$ROOT/pyproject.toml" "$ROOT/scripts/_setup.sh" | sha256sum | cut -c1-16)"
    # One stamp per set of extras, so that ./scripts/test and ./scripts/demo do not
    # re-install each other's set.
    local stamp="$VENV/.uasfault-stamp-${extras//,/-}"
    if [ -f "$stamp" ] && grep -qx -- "$want" "$stamp"; then
        return 0
    fi
    echo "[setup] installing uasfault-env[$extras] into .venv (first run only)"
    "$PY" -m pip install -q --upgrade pip >/dev/null
    if [[ "$extras" == *rl* ]]; then
        # CPU build of torch: 2.13.0 is on this machine's disk; any other would pull CUDA.
        "$PY" -m pip install -q "torch==2.13.0"
    fi
    "$PY" -m pip install -q -e "$ROOT[$extras]"
    echo "$want" >"$stamp"
}
