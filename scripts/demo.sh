#!/usr/bin/env bash
# The main job on built-in data, from a new machine: installs what is missing,
# builds the `spot` command line, simulates paper 1's over-exposed LED discs and
# paper 2's small Gaussian spots, detects them with every method, and prints
# accuracy tables (bias, std, RMSE, RMSE / Cramér–Rao bound, recall).
#
#   bash scripts/demo.sh [OUTPUT_DIR]      (default: ./demo-output)
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export PATH="$HOME/.cargo/bin:$PATH"

out="${1:-demo-output}"
mkdir -p "$out"
echo "[demo] building spot (release; a few minutes the first time)" >&2
cargo build --release -q -p spot-cli
spot=target/release/spot

echo "[demo] paper 1 scene: 9 over-exposed discs of D = 12 px per frame, 'mid' noise, 20 frames" >&2
"$spot" simulate paper1-discs --out "$out/paper1" --frames 20 --diameter 12 --noise mid --seed 1
for m in adaptive zernike gauss centroid; do
  "$spot" detect "$out/paper1" -m "$m" -o "$out/paper1-$m.csv" --no-progress
done

echo "[demo] paper 2 scene: Gaussian spots, sigma = 2 px, SNR 20 dB, 16 per frame, 20 frames" >&2
"$spot" simulate paper2-snr --out "$out/paper2" --frames 20 --snr 20 --set spots_per_frame=16 --seed 1
for m in fpga fpga-fixed gauss centroid; do
  "$spot" detect "$out/paper2" -m "$m" -o "$out/paper2-$m.csv" --no-progress
done

echo
echo "================ paper 1: over-exposed discs ================"
"$spot" eval --truth "$out/paper1/truth.csv" --results "$out"/paper1-{adaptive,zernike,gauss,centroid}.csv | tail -n +2
echo
echo "================ paper 2: small Gaussian spots, 20 dB ================"
"$spot" eval --truth "$out/paper2/truth.csv" --results "$out"/paper2-{fpga,fpga-fixed,gauss,centroid}.csv | tail -n +2
echo
echo "[demo] frames, truth and results are in $out/ (spot --help for more)" >&2
