#!/usr/bin/env bash
# Tests the Python wheel: builds it (release, abi3), builds the `spot` CLI the
# tests compare against, then for each Python version installs the wheel and the
# pinned test dependencies into a fresh venv and runs pytest there (against the
# installed wheel, never the source tree). Idempotent; prints a summary.
#
#   bash scripts/test-python.sh                    # every pyenv 3.9.* and 3.13.*, else python3
#   SPOT_PYTHONS="python3.11" bash scripts/test-python.sh
#   SPOT_WHEEL=target/wheels/spot-....whl bash scripts/test-python.sh   # reuse a built wheel
#   bash scripts/test-python.sh -k detect          # extra arguments go to pytest
set -uo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
export PATH="$HOME/.cargo/bin:$PATH"

say() { printf '\033[1m[test-python]\033[0m %s\n' "$*" >&2; }
# shellcheck source=python-env.sh
. scripts/python-env.sh

if [ -n "${SPOT_WHEEL:-}" ]; then
  wheel=$SPOT_WHEEL
else
  wheel=$(bash scripts/build-wheel.sh | tail -n 1) || { say "wheel build failed"; exit 1; }
fi
[ -f "$wheel" ] || { say "no wheel at $wheel"; exit 1; }

say "cargo build -p spot-cli (the reference the bit-identity tests compare against)"
cargo build -p spot-cli --quiet || { say "CLI build failed"; exit 1; }
export SPOT_CLI="$ROOT/target/debug/spot"

pythons=()
if [ -n "${SPOT_PYTHONS:-}" ]; then
  read -r -a pythons <<< "$SPOT_PYTHONS"
else
  for pat in "$HOME"/.pyenv/versions/3.9.*/bin/python "$HOME"/.pyenv/versions/3.13.*/bin/python; do
    [ -x "$pat" ] && pythons+=("$pat")
  done
  [ ${#pythons[@]} -eq 0 ] && pythons=(python3)
fi

declare -a summary
status=0
declare -a measured
for py in "${pythons[@]}"; do
  ensure_venv "$py" || { status=1; summary+=("$py: cannot create a venv"); continue; }
  ver=$("$py" -c 'import sys; print("%d.%d.%d" % sys.version_info[:3])') || { say "$py does not run"; status=1; continue; }
  venv="$ROOT/target/py-test-$ver"
  say "Python $ver: fresh venv $venv"
  rm -rf "$venv"
  "$py" -m venv "$venv" || { status=1; summary+=("Python $ver: venv failed"); continue; }
  vpy="$venv/bin/python"
  "$vpy" -m pip install --quiet --disable-pip-version-check -r crates/spot-py/tests/requirements.txt \
    || { status=1; summary+=("Python $ver: test dependencies failed to install"); continue; }
  "$vpy" -m pip install --quiet --disable-pip-version-check --no-deps "$wheel" \
    || { status=1; summary+=("Python $ver: wheel failed to install"); continue; }
  log="$venv/pytest.log"
  # Run from the venv so that `import spot` can only find the installed wheel.
  (cd "$venv" && SPOT_EXPECT_INSTALLED=1 "$vpy" -m pytest -p no:cacheprovider --import-mode=importlib \
      -q -rs "$ROOT/crates/spot-py/tests" "$@") 2>&1 | tee "$log"
  rc=${PIPESTATUS[0]}
  [ "$rc" -ne 0 ] && status=1
  summary+=("Python $ver: $(grep -E '^[=]* ?[0-9]+ (passed|failed|error)|no tests ran' "$log" | tail -n 1 | tr -d '=' | sed 's/^ *//')")
  while IFS= read -r line; do measured+=("Python $ver: $line"); done \
    < <(awk '/= spot measurements =/ {on=1; next} on && (/^=/ || / (passed|failed|error)/) {on=0} on' "$log")
done

printf '\n\033[1m== Python wheel summary\033[0m (%s, %s KiB)\n' "$(basename "$wheel")" "$(du -k "$wheel" | cut -f1)"
for line in "${summary[@]}"; do echo "  $line"; done
if [ ${#measured[@]} -gt 0 ]; then
  printf '\033[1m== measured (printed, not asserted)\033[0m\n'
  for line in "${measured[@]}"; do echo "  $line"; done
fi
exit $status
