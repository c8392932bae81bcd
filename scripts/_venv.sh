# Sourced by scripts/run and scripts/test: make .venv (if missing) and install
# the package into it (again whenever pyproject.toml, setup.py or the extension's native.c changed since).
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
# reinstall when the package description or the compiled extension's source is newer than the last install
newer=""
for f in "$root/pyproject.toml" "$root/setup.py" "$root/pps3_pin/codegen/native.c"; do
    [ -f "$stamp" ] && [ "$f" -nt "$stamp" ] && newer="$f"
done
if [ ! -f "$stamp" ] || [ -n "$newer" ]; then
    start=$SECONDS
    echo "pps3: installing pps3-pin${extras:+[$extras]} and its dependencies into $venv" >&2
    echo "pps3: (a first install downloads about 1.2 GB: Pinocchio, MuJoCo, matplotlib...; 1-3 minutes)" >&2
    "$venv/bin/python" -m pip install --quiet --upgrade pip >&2
    # pip's own progress: one line per package it collects, so a long first install is not silent
    log="$venv/pip-install.log"
    set +o pipefail
    "$venv/bin/python" -m pip install --progress-bar off -e "$root${extras:+[$extras]}" 2>&1 | tee "$log" \
        | { grep --line-buffered -E '^(Collecting|Successfully installed)' || true; } | sed -u 's/^/pps3:   /' >&2
    status=${PIPESTATUS[0]}
    set -o pipefail
    [ "$status" -eq 0 ] || { tail -n 20 "$log" >&2; echo "pps3: pip install failed (log: $log)" >&2; exit 1; }
    echo "pps3: installed in $((SECONDS - start)) s" >&2
    touch "$stamp"
fi
export PATH="$venv/bin:$PATH"
cd "$root"
