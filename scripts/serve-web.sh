#!/usr/bin/env bash
# Serves the web viewer built by scripts/build-web.sh on http://127.0.0.1:PORT/
#
#   scripts/serve-web.sh [PORT] [DIR]    (defaults: 8765, target/web)
#
# Only on the loopback interface. Python's http.server sends .wasm as
# application/wasm, which the browser's streaming compile needs.
set -euo pipefail
cd "$(dirname "$0")/.."
PORT="${1:-8765}"
DIR="${2:-target/web}"
if [ ! -f "$DIR/index.html" ]; then
    echo "no $DIR/index.html: run scripts/build-web.sh first" >&2
    exit 2
fi
echo "serving $DIR on http://127.0.0.1:$PORT/  (Ctrl-C to stop)" >&2
exec python3 -m http.server "$PORT" --bind 127.0.0.1 --directory "$DIR"
