#!/usr/bin/env bash
# Runs every test of the workspace (what CI runs). Installs what is missing first.
set -euo pipefail
cd "$(dirname "$0")/.."
export SPOT_SETUP_FULL=1
bash scripts/setup.sh
export PATH="$HOME/.cargo/bin:$PATH"

step() { printf '\n\033[1m== %s\033[0m\n' "$*" >&2; }

step "cargo test (core, CLI, integration tests)"
cargo test

step "spot-core builds for wasm32 without default features"
cargo build -p spot-core --no-default-features --target wasm32-unknown-unknown

step "Python wheel: build (abi3, release), install in fresh venvs, pytest"
bash scripts/test-python.sh

step "viewer: headless egui tests, web build in headless Chromium, native under Xvfb"
bash scripts/test-viewer.sh
