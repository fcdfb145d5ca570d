#!/usr/bin/env bash
# Creates (idempotently) the Python venv the optional `mujoco` cargo feature of omrl-sim runs
# MuJoCo from (docs/physics.md §3.3): PyPI mujoco 4.0.1, the version the reference numbers were taken
# with. Usage: scripts/setup-mujoco.sh [VENV_DIR]   (default: .venv-mujoco at the repo root).
# Then: OMRL_MUJOCO_VENV=<dir> cargo test -p omrl-sim --features mujoco
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${1:-$root/.venv-mujoco}"
want="4.0.1"
if [ -x "$venv/bin/python" ] && "$venv/bin/python" -c "import mujoco, sys; sys.exit(mujoco.__version__ != '$want')" 2>/dev/null; then
    echo "mujoco $want already in $venv"
    exit 0
fi
python3 -m venv "$venv"
"$venv/bin/pip" install --quiet "mujoco==$want"
"$venv/bin/python" -c "import mujoco; print('mujoco', mujoco.__version__, 'in', '$venv')"
