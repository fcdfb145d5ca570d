#!/usr/bin/env bash
# Cross-architecture check of docs/determinism.md: build the golden-snapshot tests for
# aarch64-unknown-linux-gnu and run them under qemu-user. They compare against the same
# snapshots as on x86-64, so a pass means the same bytes on both architectures.
#
# Needs (Debian): gcc-aarch64-linux-gnu qemu-user; and `rustup target add aarch64-unknown-linux-gnu`.
# Usage: scripts/test-aarch64.sh [cargo test filters…]
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_LINKER=aarch64-linux-gnu-gcc
export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_RUNNER="qemu-aarch64 -L /usr/aarch64-linux-gnu"
export CC_aarch64_unknown_linux_gnu=aarch64-linux-gnu-gcc
# insta must compare, never write: a mismatch is a failure.
export INSTA_UPDATE=no
# Every golden snapshot (stores, every method's records, every file of a CSRO run, locomotion
# rollouts, the ant's and humanoid's included); the cheetah, ant and humanoid training tests
# collect 40 locomotion tasks, which takes most of the emulated time (the humanoid's every-method
# test alone takes ≈ 9 min natively here), so they are left to the native run (the ant's and
# humanoid's physics are checked here by their rollout snapshots).
cargo test --target aarch64-unknown-linux-gnu -p omrl-tests \
    --test collect_ci --test train_ci --test locomotion_snapshots "$@" -- --skip ci_cheetah_run --skip ci_ant_goal_run --skip ci_humanoid_dir
