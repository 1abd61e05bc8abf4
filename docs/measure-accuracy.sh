#!/usr/bin/env bash
# Measures beadscope's accuracy on synthetic recordings against their truth, for both
# cameras and several seeds, with and without sub-pixel edges. Output: the lines of
# docs/accuracy.md's table. Run from the repository root.
set -euo pipefail
cargo build --release -q
bin=target/release/beadscope
for camera in xiris nit; do
  frames=240; [ "$camera" = nit ] && frames=400
  for seed in 1 2 3; do
    for mode in subpixel plain; do
      flag=""; [ "$mode" = plain ] && flag="--no-subpixel"
      out=$($bin demo --camera "$camera" --frames "$frames" --seed "$seed" --saturation-rate 0.1 $flag)
      line=$(echo "$out" | grep -A1 "width error")
      median=$(echo "$line" | sed -n 's/.*median \([0-9.]*\) px.*/\1/p')
      p95=$(echo "$line" | sed -n 's/.*percentile \([0-9.]*\) px.*/\1/p')
      max=$(echo "$line" | sed -n 's/.*max \([0-9.]*\) px.*/\1/p')
      valid=$(echo "$line" | sed -n 's/.*valid \([0-9.]*\) %.*/\1/p')
      rej=$(echo "$line" | sed -n 's/.*; \([0-9]* of [0-9]*\) short.*/\1/p')
      echo "| $camera | $seed | $frames | $mode | $median | $p95 | $max | $valid | $rej |"
    done
  done
done
