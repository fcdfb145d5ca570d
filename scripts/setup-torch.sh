#!/usr/bin/env bash
# Creates (idempotently) the Python venv that the side-by-side speed comparison runs PyTorch from
# (scripts/compare-pytorch.sh, docs/anchors.md): torch 2.15 from PyPI, the version the anchors
# were taken with. A benchmark, never part of `cargo test`.
# Usage: scripts/setup-torch.sh [VENV_DIR]   (default: .venv-torch at the repo root).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
exec "$root/scripts/setup-venv.sh" torch 2.15.0 "${1:-$root/.venv-torch}" numpy
