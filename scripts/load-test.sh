#!/usr/bin/env bash
# Load test of `spot detect`: does memory stay flat over a long batch?
#
# Writes 20 000 small frames once (64x64 8-bit PGM, three spots each, 20
# variants; ~80 MB in target/load-test/frames), then runs `spot detect` on the
# first 1 000 and on all 20 000 frames, for the parallel path (-j 2, CSV and
# JSON) and the sequential tracker path (--track), and prints the peak RSS of
# each run (getrusage of the child: the kernel's high-water mark, not a
# sample) and the ratio 20 000 / 1 000. A ratio near 1 is flat memory; what
# does grow with the batch is the list of input paths (kept to sort and number
# the frames, about 0.2 KB per frame).
#
#   bash scripts/load-test.sh                       # builds target/release/spot
#   SPOT_BIN=target/debug/spot bash scripts/load-test.sh
#
# Not run in CI: about 1-2 min with a release build on 2 cores (the frames are
# written once and reused), plus the release build itself if it is missing.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
export PATH="$HOME/.cargo/bin:$PATH"
say() { printf '\033[1m[load-test]\033[0m %s\n' "$*" >&2; }

BIN=${SPOT_BIN:-}
if [ -z "$BIN" ]; then
  say "cargo build --release -p spot-cli"
  cargo build --release -p spot-cli --quiet
  BIN=$ROOT/target/release/spot
fi
WORK=$ROOT/target/load-test
FRAMES=$WORK/frames
N=20000

if [ "$(find "$FRAMES" -name 'f*.pgm' 2>/dev/null | wc -l)" -ne "$N" ]; then
  say "writing $N frames into $FRAMES"
  rm -rf "$FRAMES"
  mkdir -p "$FRAMES"
  python3 - "$FRAMES" "$N" <<'EOF'
import math, sys
out, n = sys.argv[1], int(sys.argv[2])
size = 64
variants = []
for v in range(20):
    spots = [(14.3 + 0.05 * v, 17.6), (44.2, 40.1 - 0.05 * v), (28.0, 52.4)]
    px = bytearray()
    for y in range(size):
        for x in range(size):
            val = 10 + ((x * 7 + y * 13 + v) % 5)  # a little texture so the noise is not 0
            for cx, cy in spots:
                val += 180 * math.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * 1.6 ** 2))
            px.append(min(255, int(val)))
    variants.append(b"P5\n%d %d\n255\n" % (size, size) + bytes(px))
for k in range(n):
    with open(f"{out}/f{k:05}.pgm", "wb") as f:
        f.write(variants[k % 20])
EOF
fi

# peak_rss ARGS...: runs spot with ARGS, prints "<peak RSS KiB> <seconds> <exit code>".
peak_rss() {
  python3 - "$BIN" "$@" <<'EOF'
import resource, subprocess, sys, time
t = time.monotonic()
p = subprocess.run(sys.argv[1:], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
dt = time.monotonic() - t
kib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss  # KiB on Linux
print(kib, f"{dt:.1f}", p.returncode)
if p.returncode != 0:
    sys.stderr.write(p.stderr.decode())
EOF
}

printf '\n%-34s %12s %12s %8s %9s %9s\n' "run" "1000: KiB" "20000: KiB" "ratio" "1000: s" "20000: s"
status=0
for mode in "csv -j 2" "json -j 2" "csv --track"; do
  set -- $mode
  fmt=$1; shift
  read -r small t_small rc1 < <(peak_rss detect "$FRAMES/f00*.pgm" --no-progress "$@" -o "$WORK/out-1000.$fmt")
  read -r big t_big rc2 < <(peak_rss detect "$FRAMES" --no-progress "$@" -o "$WORK/out-20000.$fmt")
  [ "$rc1" = 0 ] && [ "$rc2" = 0 ] || { say "a run failed ($rc1, $rc2)"; status=1; }
  ratio=$(python3 -c "print(f'{$big / $small:.2f}')")
  printf '%-34s %12s %12s %8s %9s %9s\n' "detect -m gauss $fmt $*" "$small" "$big" "$ratio" "$t_small" "$t_big"
done
echo
say "binary: $BIN; frames: $N x 64x64 PGM; peak RSS from getrusage(RUSAGE_CHILDREN)"
exit $status
