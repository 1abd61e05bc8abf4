#!/usr/bin/env bash
# Measures the width error on compressed, low-rate video: `beadscope synth`'s 640×480 camera
# (--camera vga, 0.111 mm/px) at 30 frames/s, a dark bead (`polarity = "dark"`) with fume
# plumes crossing the measuring line (--plume), encoded by ffmpeg's libx264 at CRF 23, 28
# and 35 (`ffmpeg -framerate 30 -i %06d.png -c:v libx264 -crf N -pix_fmt yuv420p`, which
# `beadscope demo --crf N` runs) and measured from the MP4; frames pair with the truth by
# index; the last column is the share of the valid measurable frames whose |width error| lies
# within twice their `width_u_mm`. `before` measures with `[measure] min_local_contrast = 0`
# (no step 9b), `after` with the default. Output: the lines of docs/accuracy.md's "Compressed
# video" table. Run from the repository root; needs ffmpeg. FRAMES (default 150), SEEDS
# (default "1 2 3") and PLUME (default 0.5) set the recordings.
set -euo pipefail
cargo build --release -q
bin=target/release/beadscope
frames=${FRAMES:-150}
plume=${PLUME:-0.5}
for seed in ${SEEDS:-1 2 3}; do
  for crf in 23 28 35; do
    for mode in before after; do
      flag=""; [ "$mode" = before ] && flag="--min-local-contrast 0"
      out=$($bin demo --camera vga --fps 30 --frames "$frames" --seed "$seed" --dark --plume "$plume" --crf "$crf" $flag)
      line=$(echo "$out" | grep -A3 "width error")
      median=$(echo "$line" | sed -n 's/.*| median \([0-9.]*\) px.*/\1/p')
      p95=$(echo "$line" | sed -n 's/.*percentile \([0-9.]*\) px.*/\1/p')
      signed=$(echo "$line" | sed -n 's/.*truth): median \([-+0-9.]*\) px.*/\1/p')
      valid=$(echo "$line" | sed -n 's/.*valid \([0-9.]*\) %.*/\1/p')
      rej=$(echo "$line" | sed -n 's/.*; \([0-9]* of [0-9]*\) short.*/\1/p')
      coverage=$(echo "$line" | sed -n 's/.*px, \([0-9.]*\) % of the errors within.*/\1/p')
      echo "| $seed | $crf | $mode | $median | $p95 | $signed | $valid | $rej | $coverage % |"
    done
  done
done
