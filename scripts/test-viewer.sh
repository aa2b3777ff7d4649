#!/usr/bin/env bash
# Everything that checks the viewer, installing what it needs first (idempotent):
#   1. headless UI tests (egui_kittest) — `cargo test -p spot-viewer`;
#   2. the web build, served on 127.0.0.1, loaded in headless Chromium: waits for
#      the app's "first detection drawn" flag, checks the number of spots against
#      the truth and that nothing panicked, saves screenshots;
#   3. the native binary under Xvfb: the same check on its stdout report, and
#      screenshots (whole frame, zoomed to a spot, the 2432×2048 LED target).
# Screenshots and numbers go to target/viewer-check/.
#
#   scripts/test-viewer.sh [--skip-install] [--skip-web] [--skip-native] [--skip-unit]
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
export PATH="$HOME/.cargo/bin:$PATH"
OUT="$ROOT/target/viewer-check"
mkdir -p "$OUT"
INSTALL=1 WEB=1 NATIVE=1 UNIT=1
for a in "$@"; do
    case "$a" in
        --skip-install) INSTALL=0 ;;
        --skip-web) WEB=0 ;;
        --skip-native) NATIVE=0 ;;
        --skip-unit) UNIT=0 ;;
        *) echo "unknown option $a" >&2; exit 2 ;;
    esac
done
step() { printf '\n\033[1m== %s\033[0m\n' "$*" >&2; }
fail() { echo "FAILED: $*" >&2; exit 1; }
PIDS=()
cleanup() { for p in "${PIDS[@]}"; do kill "$p" 2>/dev/null || true; done; }
trap cleanup EXIT

if [ "$INSTALL" = 1 ]; then
    step "installing what is missing"
    need=()
    command -v curl >/dev/null || need+=(curl)
    command -v Xvfb >/dev/null || need+=(xvfb)
    command -v import >/dev/null || need+=(imagemagick)
    command -v chromium >/dev/null || need+=(chromium)
    command -v chromedriver >/dev/null || need+=(chromium-driver)
    dpkg -s libgl1-mesa-dri >/dev/null 2>&1 || need+=(libgl1-mesa-dri)
    dpkg -s libegl1 >/dev/null 2>&1 || need+=(libegl1)
    dpkg -s libxkbcommon-x11-0 >/dev/null 2>&1 || need+=(libxkbcommon-x11-0)
    if [ ${#need[@]} -gt 0 ]; then
        SUDO=""; [ "$(id -u)" = 0 ] || SUDO=sudo
        $SUDO apt-get update -qq
        DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need[@]}"
    fi
    rustup target list --installed | grep -qx wasm32-unknown-unknown || rustup target add wasm32-unknown-unknown
    if ! wasm-bindgen --version 2>/dev/null | grep -q " 0.2.130$"; then
        cargo install wasm-bindgen-cli --version 0.2.130
    fi
    VENV="$ROOT/target/viewer-venv"
    if [ ! -x "$VENV/bin/python" ] || ! "$VENV/bin/python" -c "import selenium" 2>/dev/null; then
        # shellcheck source=python-env.sh
        . scripts/python-env.sh
        ensure_venv python3
        python3 -m venv "$VENV"
        "$VENV/bin/pip" install -q "selenium==4.51.0"
    fi
fi
PY="$ROOT/target/viewer-venv/bin/python"

free_port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }

if [ "$UNIT" = 1 ]; then
    step "headless UI tests (egui_kittest)"
    cargo test -p spot-viewer -- --nocapture 2>&1 | tee "$OUT/unit-tests.log"
fi

if [ "$WEB" = 1 ]; then
    step "web build"
    bash scripts/build-web.sh "$ROOT/target/web" | tee "$OUT/web-build.log"
    step "web smoke test (headless Chromium)"
    PORT=$(free_port)
    python3 -m http.server "$PORT" --bind 127.0.0.1 --directory "$ROOT/target/web" >"$OUT/http.log" 2>&1 &
    PIDS+=($!)
    for _ in $(seq 50); do curl -sf "http://127.0.0.1:$PORT/" >/dev/null && break; sleep 0.1; done
    "$PY" crates/spot-viewer/web/smoke_test.py "http://127.0.0.1:$PORT" "$OUT" || fail "web smoke test"
fi

if [ "$NATIVE" = 1 ]; then
    step "native binary under Xvfb"
    # The test profile (opt-level 2) shares its build with `cargo test -p spot-viewer`
    # above, so this is no second build of egui; it lands in target/debug/.
    cargo build --profile test -p spot-viewer --bin spot-viewer
    BIN="$ROOT/target/debug/spot-viewer"
    DISP=":$(( 90 + RANDOM % 9 ))"
    Xvfb "$DISP" -screen 0 1280x800x24 -nolisten tcp >"$OUT/xvfb.log" 2>&1 &
    PIDS+=($!)
    sleep 1
    # run NAME EXPECTED_SPOTS ARGS...: start, wait for the report, screenshot, stop.
    run_native() {
        local name=$1 want=$2; shift 2
        local log="$OUT/$name.log"
        DISPLAY="$DISP" "$BIN" --fresh --report "$@" >"$log" 2>&1 &
        local pid=$!
        PIDS+=($pid)
        local line=""
        for _ in $(seq 600); do
            line=$(grep -m1 "first detection drawn" "$log" 2>/dev/null || true)
            [ -n "$line" ] && break
            kill -0 "$pid" 2>/dev/null || break
            sleep 0.2
        done
        [ -n "$line" ] || { cat "$log" >&2; fail "$name: no detection report"; }
        if [ "${WAIT_BENCH:-0}" = 1 ]; then
            for _ in $(seq 600); do grep -q "ui frame time" "$log" 2>/dev/null && break; sleep 0.2; done
        fi
        sleep 1.5
        DISPLAY="$DISP" import -window root "$OUT/$name.png"
        grep -q "panicked" "$log" && { cat "$log" >&2; fail "$name: panicked"; }
        kill "$pid" 2>/dev/null || true
        wait "$pid" 2>/dev/null || true
        echo "$name: $line"
        local spots truth
        spots=$(sed -E 's/.* spots ([0-9]+).*/\1/' <<<"$line")
        truth=$(sed -E 's/.* truth ([0-9-]+).*/\1/' <<<"$line")
        [ "$spots" = "$want" ] || fail "$name: $spots spots, want $want"
        [ "$truth" = "$want" ] || fail "$name: truth $truth, want $want"
        grep "ui frame time" "$log" || true
    }
    run_native native-frame 9 --scenario paper1-discs --method adaptive
    run_native native-zoom 9 --scenario paper1-discs --method adaptive --focus-spot 4 --zoom 40
    run_native native-fpga 12 --scenario paper2-small --method fpga
    run_native native-led-zoom 12 --scenario led-target --frames 1 --method adaptive --focus-spot 5 --zoom 24
    WAIT_BENCH=1 run_native native-led 12 --scenario led-target --frames 1 --method adaptive --bench-frames 60
fi

step "done: screenshots and logs in $OUT"
ls -l "$OUT"
