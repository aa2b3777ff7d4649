#!/usr/bin/env bash
# Builds the web viewer as static files: a release wasm32 build of the
# spot-viewer library, wasm-bindgen (pinned to the crate's 0.2.130), and the
# hand-written index.html. No trunk, no wasm-opt (Debian's breaks the output).
#
#   scripts/build-web.sh [OUT_DIR]      (default: target/web)
#
# Then serve OUT_DIR over http (scripts/serve-web.sh) and open it in a browser.
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$HOME/.cargo/bin:$PATH"
OUT="${1:-target/web}"
WB_VERSION=0.2.130

if ! rustup target list --installed | grep -qx wasm32-unknown-unknown; then
    rustup target add wasm32-unknown-unknown
fi
if ! wasm-bindgen --version 2>/dev/null | grep -q " $WB_VERSION\$"; then
    echo "installing wasm-bindgen-cli $WB_VERSION (about 6 minutes) ..." >&2
    # Not --locked: a locked dependency of this version is missing from the registry here.
    cargo install wasm-bindgen-cli --version "$WB_VERSION"
fi

cargo build --release --target wasm32-unknown-unknown -p spot-viewer --lib
mkdir -p "$OUT"
wasm-bindgen --target web --no-typescript --out-dir "$OUT" \
    target/wasm32-unknown-unknown/release/spot_viewer.wasm
cp crates/spot-viewer/web/index.html "$OUT/index.html"
size=$(stat -c %s "$OUT/spot_viewer_bg.wasm")
gz=$(gzip -9 -c "$OUT/spot_viewer_bg.wasm" | wc -c)
echo "web viewer in $OUT: spot_viewer_bg.wasm $((size / 1024)) KiB ($((gz / 1024)) KiB gzipped)"
