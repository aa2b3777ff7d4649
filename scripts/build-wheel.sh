#!/usr/bin/env bash
# Builds the Python wheel of spot (one abi3 wheel for CPython >= 3.9) into
# target/wheels/. Idempotent: maturin 1.16.0 is installed into a tool venv
# under target/ the first time.
#
#   bash scripts/build-wheel.sh          # release build (what users install)
#   pip install target/wheels/spot-*.whl
#
# Environment: PYTHON (interpreter for the tool venv, default python3),
# SPOT_WHEEL_PROFILE (cargo profile, default release).
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$HOME/.cargo/bin:$PATH"

say() { printf '\033[1m[build-wheel]\033[0m %s\n' "$*" >&2; }
# shellcheck source=python-env.sh
. scripts/python-env.sh

PY=${PYTHON:-python3}
TOOLS=target/py-tools
if ! "$TOOLS/bin/maturin" --version 2>/dev/null | grep -q '^maturin 1\.16\.0$'; then
  say "installing maturin 1.16.0 into $TOOLS"
  ensure_venv "$PY"
  rm -rf "$TOOLS"
  "$PY" -m venv "$TOOLS"
  "$TOOLS/bin/python" -m pip install --quiet --disable-pip-version-check maturin==1.16.0
fi

rm -f target/wheels/spot-*.whl
profile=${SPOT_WHEEL_PROFILE:-release}
say "maturin build --profile $profile (crates/spot-py)"
"$TOOLS/bin/maturin" build --profile "$profile" --manifest-path crates/spot-py/Cargo.toml \
  --interpreter "$("$TOOLS/bin/python" -c 'import sys; print(sys.executable)')" --out target/wheels >&2
wheel=$(ls target/wheels/spot-*.whl)
say "built $wheel ($(du -k "$wheel" | cut -f1) KiB)"
echo "$wheel"
