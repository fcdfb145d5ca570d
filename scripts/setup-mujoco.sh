#!/usr/bin/env bash
# Creates (idempotently) the Python venv the optional `mujoco` cargo feature of omrl-sim runs
# MuJoCo from (docs/physics.md §3.3): PyPI mujoco 4.0.1, the version the reference numbers were taken
# with. Usage: scripts/setup-mujoco.sh [VENV_DIR]   (default: .venv-mujoco at the repo root).
# Then: OMRL_MUJOCO_VENV=<dir> cargo test -p omrl-sim --features mujoco
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
exec "$root/scripts/setup-venv.sh" mujoco 4.0.1 "${1:-$root/.venv-mujoco}"
