#!/usr/bin/env bash
# Create .venv and install cpt_predictor with its pinned dependencies (requirements.txt).
# Idempotent: re-installs only when requirements.txt or setup.py changed since the last run.
# Usage: bash scripts/bootstrap.sh        (prints the venv's python path on the last line)
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
venv="${CPT_VENV:-$root/.venv}"
python="${PYTHON:-python3}"
stamp="$venv/.cpt_bootstrap_stamp"
want=$(cat "$root/requirements.txt" "$root/setup.py" | sha256sum | cut -d' ' -f1)

if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ] && [ -x "$venv/bin/python" ]; then
  echo "$venv/bin/python"
  exit 0
fi
echo "bootstrap: creating $venv and installing pinned dependencies (about a minute)..." >&2
if [ ! -x "$venv/bin/python" ]; then
  "$python" -m venv "$venv"
fi
log="$venv/bootstrap.log"
pip_install() {
  if ! "$venv/bin/python" -m pip install --disable-pip-version-check "$@" >>"$log" 2>&1; then
    echo "bootstrap: 'pip install $*' failed; the last lines of $log:" >&2
    tail -n 30 "$log" >&2
    exit 1
  fi
}
: >"$log"
pip_install -r "$root/requirements.txt"
pip_install --no-deps -e "$root"
# compile the utility solver's kernel once (numba caches it under cpt_predictor/utility/__pycache__)
if ! "$venv/bin/python" -c "from cpt_predictor.utility.solver import warm_up; warm_up()" >>"$log" 2>&1; then
  echo "bootstrap: compiling the solver kernel failed; the last lines of $log:" >&2
  tail -n 30 "$log" >&2
  exit 1
fi
echo "$want" > "$stamp"
echo "bootstrap: done" >&2
echo "$venv/bin/python"
