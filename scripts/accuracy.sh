#!/usr/bin/env bash
# Scores every method on the scenes a stranger's camera gives (issue 12: close
# pairs, hot pixels and cosmic rays, gradients and vignetting, structured
# backgrounds, 12-bit data in 16-bit words with and without sBIT, saturated
# small spots, borders, a crowded star field) and on the two papers' scenes,
# against the Cramér–Rao bound of each scene, and writes docs/accuracy.md.
#
#   bash scripts/accuracy.sh [METHOD...]        (default: every method `spot methods` lists)
#   ACCURACY_OUT=docs/accuracy.md  ACCURACY_WORK=target/accuracy  ACCURACY_SMOKE=1 (one tiny family)
#   ACCURACY_SPOT=path/to/spot (use that binary instead of building the release CLI)
#
# Cost: builds the release CLI once, then simulates each family with seed 12
# and a modest number of frames and runs `spot detect` for each method; about
# 5–10 minutes on 2 cores for all methods (the end of the page records the run's
# time). Not run in CI; CI runs the smoke mode (one tiny family, seconds).
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$HOME/.cargo/bin:$PATH"

out="${ACCURACY_OUT:-docs/accuracy.md}"
work="${ACCURACY_WORK:-target/accuracy}"
smoke="${ACCURACY_SMOKE:-0}"
seed=12
start=$(date +%s)

if [ -n "${ACCURACY_SPOT:-}" ]; then
  spot="$ACCURACY_SPOT"
else
  echo "[accuracy] building spot (release)" >&2
  cargo build --release -q -p spot-cli
  spot=target/release/spot
fi

if [ "$#" -gt 0 ]; then
  methods=("$@")
else
  mapfile -t methods < <("$spot" methods | awk '{print $1}')
fi

# label | scenario | frames | extra simulate arguments | what it tests
families=(
  "paper1-discs|paper1-discs|20||paper 1's over-exposed discs, D = 12 px, noise mid (reference: the adaptive path's scene)"
  "paper2-snr|paper2-snr|20|--snr 20 --set spots_per_frame=16|paper 2's σ = 2 px spots at 20 dB (reference: the Gaussian fit's scene)"
  "pairs 1 FWHM|pairs|20|--set separation_fwhm=1|two σ = 1.2 px spots 1 FWHM apart, 1:1"
  "pairs 1.5 FWHM|pairs|20|--set separation_fwhm=1.5|two spots 1.5 FWHM apart, 1:1"
  "pairs 2 FWHM|pairs|20|--set separation_fwhm=2|two spots 2 FWHM apart, 1:1"
  "pairs 3 FWHM|pairs|20|--set separation_fwhm=3|two spots 3 FWHM apart, 1:1"
  "pairs 2 FWHM 1:10|pairs|20|--set separation_fwhm=2 --set flux_ratio=10|two spots 2 FWHM apart, flux ratio 1:10"
  "pairs 3 FWHM 1:10|pairs|20|--set separation_fwhm=3 --set flux_ratio=10|two spots 3 FWHM apart, flux ratio 1:10"
  "hot-pixels|hot-pixels|20||discs and small Gaussians with 300 hot, 100 dead pixels and 20 cosmic-ray tracks per frame"
  "gradient 0.15|gradient|20||linear background 0.15 DN/px (8 bit), random direction"
  "gradient 0.2|gradient|20|--set gradient=0.2|linear background 0.2 DN/px"
  "vignetting 0.4|gradient|20|--set gradient=0 --set vignetting=0.4|radial fall-off, 40 % in the corners"
  "structured|structured|20||rings, a streak and the wings of a beam between 9 spots (false-positive check)"
  "depth12|depth12|10||12-bit data in 16-bit words, unshifted (max ≤ 4095), no sBIT"
  "depth12 sBIT|depth12|10|--set sbit=true|unshifted, PNG sBIT = 12"
  "depth12 <<4|depth12|10|--set shift_bits=4|shifted by 4 bits (×16), no sBIT"
  "depth12 <<4 sBIT|depth12|10|--set shift_bits=4 --set sbit=true|shifted by 4 bits, PNG sBIT = 12"
  "saturated-small|saturated-small|20||12-bit Gaussians Ø 4–7 px, peaks 1.5–4× full scale"
  "borders|borders|20||spots centred 0–3 px inside the edges and corners"
  "star-field|star-field|3||1024², 200 σ = 1.5 px stars, neighbours 4–16 px apart, 16 bit"
)
if [ "$smoke" = 1 ]; then
  families=("pairs 2 FWHM (smoke)|pairs|2|--set separation_fwhm=2 --set pairs=4|smoke test: 4 pairs, 2 frames")
fi

mkdir -p "$work" "$(dirname "$out")"
body="$work/body.md"
: >"$body"
for entry in "${families[@]}"; do
  IFS='|' read -r label scenario frames extra what <<<"$entry"
  dir="$work/$(echo "$label" | tr ' <:' '_l-')"
  rm -rf "$dir"
  echo "[accuracy] $label: simulating $frames frame(s)" >&2
  # shellcheck disable=SC2086
  "$spot" simulate "$scenario" --out "$dir/frames" --frames "$frames" --seed "$seed" $extra 2>/dev/null
  results=()
  failed=()
  for m in "${methods[@]}"; do
    t0=$(date +%s%N)
    if "$spot" detect "$dir/frames" -m "$m" -o "$dir/$m.csv" --no-progress 2>"$dir/$m.err"; then
      results+=("$dir/$m.csv")
    else
      failed+=("$m ($(tail -n 1 "$dir/$m.err"))")
    fi
    printf '[accuracy]   %-11s %6d ms\n' "$m" $((($(date +%s%N) - t0) / 1000000)) >&2
  done
  {
    echo "### $label"
    echo
    echo "$what. \`spot simulate $scenario --frames $frames --seed $seed $extra\`."
    echo
    if [ "${#results[@]}" -gt 0 ]; then
      "$spot" eval --truth "$dir/frames/truth.csv" --results "${results[@]}" --markdown
    fi
    for f in "${failed[@]}"; do
      echo
      echo "Failed: $f"
    done
    echo
  } >>"$body"
done

elapsed=$(($(date +%s) - start))
commit=$(git rev-parse --short HEAD 2>/dev/null || echo unknown)
dirty=$(git status --porcelain 2>/dev/null | grep -qv '^??' && echo " (with uncommitted changes)" || true)
{
  echo "# Accuracy on the scenes a stranger's camera gives"
  echo
  binary=""
  [ -n "${ACCURACY_SPOT:-}" ] && binary="ACCURACY_SPOT=$ACCURACY_SPOT "
  echo "Generated by \`${binary}bash scripts/accuracy.sh ${*:-}\` on $(date -u +%Y-%m-%d) at commit \`$commit\`$dirty"
  echo "in $elapsed s ($(nproc) cores). Every number is measured by that command; rerun it to regenerate this page."
  echo
  echo "Each table scores every method on one scene family (\`spot simulate --list\`; the families and their"
  echo "bounds are documented in \`spot_core::sim::scenarios\`). Detections are matched one-to-one to the truth"
  echo "within 2 px (\`spot eval\`)."
  echo
  echo "* **recall** = matched / true spots; **precision** = matched / detections (outliers, clutter and"
  echo "  split spots are false positives)."
  echo "* **bias**, **RMSE**: of estimate − truth over the matched spots, px, random sub-pixel positions."
  echo "* **CRLB**: RMS of the per-spot Cramér–Rao bounds of the matched spots (spots that share pixels are"
  echo "  bounded jointly: both positions, amplitudes, widths and the background free; clipped pixels are"
  echo "  censored). **RMSE/CRLB** = 1 is the best any unbiased estimator can do."
  echo "* **pull std**: std of (x − x_true)/sigma_x over the matched spots that report sigma_x — 1 when the"
  echo "  reported uncertainty is calibrated, > 1 when it is too small; \`-\` when the method reports none."
  echo "* **crowded**, **fallback**: fraction of the detections with that flag."
  echo
  cat "$body"
} >"$out"
echo "[accuracy] wrote $out in $elapsed s" >&2
