#!/usr/bin/env bash
# Creates (idempotently) a Python venv holding one PyPI package at one version, for the external
# systems omrl is checked against: MuJoCo (scripts/setup-mujoco.sh) and PyTorch
# (scripts/setup-torch.sh).
# Usage: scripts/setup-venv.sh PACKAGE VERSION VENV_DIR [EXTRA_PACKAGE…]
set -euo pipefail
package="$1" want="$2" venv="$3"
shift 3
if [ -x "$venv/bin/python" ] && "$venv/bin/python" -c "import $package, sys; sys.exit(not $package.__version__.startswith('$want'))" 2>/dev/null; then
    echo "$package $want already in $venv"
    exit 0
fi
python3 -m venv "$venv"
"$venv/bin/pip" install --quiet "$package==$want" "$@"
"$venv/bin/python" -c "import $package; print('$package', $package.__version__, 'in', '$venv')"
