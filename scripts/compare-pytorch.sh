#!/usr/bin/env bash
# omrl beside PyTorch on the same workloads, same machine, one run, 2 threads each (issue 15;
# results/bench/vs-pytorch.md). Builds omrl (release), makes the torch venv, runs
# benchmark/compare/vs_pytorch.py. A benchmark, never part of `cargo test`.
# Usage: scripts/compare-pytorch.sh [--out DIR] [--quick]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${OMRL_TORCH_VENV:-$root/.venv-torch}"
"$root/scripts/setup-torch.sh" "$venv" >&2
cargo build --quiet --release -p omrl-bench --manifest-path "$root/Cargo.toml"
exec "$venv/bin/python" "$root/benchmark/compare/vs_pytorch.py" --omrl "$root/target/release/omrl" "$@"
