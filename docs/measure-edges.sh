#!/usr/bin/env bash
# Measures the width error over the family of edge profiles `beadscope synth` renders
# (rounding of the bead's brightness towards its toes, edge blur, image lag), with the fitted
# toe (`[subpixel] edge = "toe"`) and with the gradient maximum (the default). Output: one line
# per profile and model: median |error|, p95, signed median (px), valid %, share within ±2u
# (docs/accuracy.md's "Edge profiles" tables put the two models side by side). Run from the repository root. FRAMES (default 30, Xiris) and NIT_FRAMES (default 100)
# set the recording lengths; constant 6.5 mm beads, 4 % flashes.
set -euo pipefail
cargo build --release -q
bin=target/release/beadscope
frames=${FRAMES:-30}
nit_frames=${NIT_FRAMES:-100}
row() { # camera rounding blur lag
  for model in toe gradient; do
    flag=""; [ "$model" = toe ] && flag="--toe-edges"
    out=$($bin demo --camera "$1" --frames "$([ "$1" = nit ] && echo "$nit_frames" || echo "$frames")" --step-width-mm 6.5 --saturation-rate 0.04 \
      --edge-rounding "$2" --edge-blur-px "$3" --image-lag "$4" $flag)
    line=$(echo "$out" | grep -A2 "width error")
    median=$(echo "$line" | sed -n 's/.*| median \([0-9.]*\) px.*/\1/p')
    p95=$(echo "$line" | sed -n 's/.*percentile \([0-9.]*\) px.*/\1/p')
    valid=$(echo "$line" | sed -n 's/.*valid \([0-9.]*\) %.*/\1/p')
    signed=$(echo "$line" | sed -n 's/.*truth): median \([-+0-9.]*\) px.*/\1/p')
    coverage=$(echo "$out" | sed -n 's/.*uncertainty: .*, \([0-9.]*\) % of the errors within.*/\1/p')
    echo "| $1 | $2 | $3 | $4 | $model | $median | $p95 | $signed | $valid | $coverage |"
  done
}
for rounding in 0 0.5 1; do
  for blur in 0.5 1.5 3; do
    for lag in 0 0.3; do row xiris "$rounding" "$blur" "$lag"; done
  done
done
for rounding in 0 0.5 1; do
  for blur in 0.6 1.5; do
    for lag in 0 0.3; do row nit "$rounding" "$blur" "$lag"; done
  done
done
