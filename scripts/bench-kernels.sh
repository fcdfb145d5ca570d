#!/usr/bin/env bash
# Speed before and after the portable kernels (docs/determinism.md), in one invocation on one
# machine: builds BASE_REV (default: the last revision on burn-flex's gemm) in a temporary git
# worktree, builds the working tree, then alternates the two binaries' `omrl bench csro` (the
# point-robot and cheetah-vel `paper` steps) and `omrl bench sac` (`paper` and `fast` updates), and
# ends with the in-process kernel comparison of the gemm_shapes example. Raw JSON goes to OUT.
#
# Usage: scripts/bench-kernels.sh [BASE_REV] [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
base="${1:-a902995}"
out="${2:-target/bench-kernels}"
mkdir -p "$out"
tree="$(mktemp -d)/base"
git worktree add --detach "$tree" "$base" >/dev/null
trap 'git worktree remove --force "$tree"' EXIT
(cd "$tree" && cargo build --release -p omrl-bench --quiet)
cargo build --release -p omrl-bench --quiet
cargo build --release -p omrl-agents --example gemm_shapes --quiet
{ lscpu | grep "Model name"; nproc; grep -o -w 'avx2\|fma\|avx512f' /proc/cpuinfo | sort -u | tr '\n' ' '; echo; } > "$out/machine.txt"
for round in 1 2; do
    for side in before after; do
        if [ "$side" = before ]; then bin="$tree/target/release/omrl"; else bin=target/release/omrl; fi
        "$bin" bench csro --steps 5 --json > "$out/csro-$side-$round.json"
        "$bin" bench sac --iters 10 --json > "$out/sac-$side-$round.json"
    done
done
target/release/examples/gemm_shapes 10 | tee "$out/gemm-shapes.md"
