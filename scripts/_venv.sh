# Sourced by scripts/run and scripts/test: make .venv (if missing) and install
# the package into it (again whenever pyproject.toml changed since the last install).
# Usage: . scripts/_venv.sh [EXTRAS]     EXTRAS e.g. "test"
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$root/.venv"
extras="${1:-}"
if [ ! -x "$venv/bin/python" ]; then
    echo "pps3: creating $venv" >&2
    python3 -m venv "$venv"
fi
stamp="$venv/.pps3-installed${extras:+-$extras}"
if [ ! -f "$stamp" ] || [ "$root/pyproject.toml" -nt "$stamp" ]; then
    echo "pps3: installing pps3-pin${extras:+[$extras]} into $venv" >&2
    "$venv/bin/python" -m pip install --quiet --upgrade pip >&2
    "$venv/bin/python" -m pip install --quiet -e "$root${extras:+[$extras]}" >&2
    touch "$stamp"
fi
export PATH="$venv/bin:$PATH"
cd "$root"
