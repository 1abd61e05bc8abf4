#!/usr/bin/env bash
# Measures a bead recorded on its own beside an earlier, still lit bead (`synth
# --earlier-bead SHARE`: its brightness over the substrate a share of the current bead's, its
# halo on the substrate, ripples on both beads) with `previous_bead_side` explicit and
# "auto", against the truth, and the share of the valid measurable frames whose |width error|
# lies within twice their `width_u_mm`. Output: the lines of docs/accuracy.md's table "A bead
# recorded beside an earlier one". Run from the repository root; needs awk and sort.
set -euo pipefail
# shellcheck source=docs/measure-common.sh
. "$(dirname "$0")/measure-common.sh"
for case in "xiris 60 0.4" "xiris 60 0.6" "xiris 60 0.8" "xiris 60 1.0" "nit 120 0.4" "nit 120 0.6" "nit 120 0.8" "nit 120 1.0"; do
  read -r camera frames share <<< "$case"
  for side in left right; do
    rec="$work/$camera-$share-$side"
    $bin synth "$rec" --camera "$camera" --frames "$frames" --seed 3 --earlier-bead "$share" --previous-side "$side" > /dev/null
    for mode in "$side" auto; do
      cfg="$rec/$mode.toml"
      { cat "$rec/config.toml"; printf '\n[layer]\nprevious_bead_side = "%s"\n' "$mode"; } > "$cfg"
      out="$rec/out-$mode"
      $bin measure "$rec/frames" --config "$cfg" --out "$out" -q > /dev/null
      th=$(head -1 "$rec/truth.csv"); wh=$(head -1 "$out/width.csv")
      # Signed width errors (measured − truth, px) of the valid measurable frames and their
      # uncertainties (px); the counts go to a file of their own.
      paste -d'|' <(tail -n +2 "$rec/truth.csv") <(tail -n +2 "$out/width.csv") | awk -F'|' \
        -v tm="$(col "$th" measurable)" -v tw="$(col "$th" width_px)" \
        -v wv="$(col "$wh" valid)" -v ww="$(col "$wh" width_px)" -v wm="$(col "$wh" width_mm)" \
        -v wu="$(col "$wh" width_u_mm)" -v counts="$rec/counts" '
        { split($1, t, ","); split($2, w, ",")
          if (t[tm] == 1) { m++; if (w[wv] == 1 && w[ww] != "") { v++; print w[ww] - t[tw], w[wu] / (w[wm] / w[ww]) } } }
        END { print m + 0, v + 0 > counts }' > "$rec/errors"
      read -r measurable valid < "$rec/counts"
      coverage=$(awk '{ a = ($1 < 0 ? -$1 : $1); n++; if (a <= 2 * $2) c++ } END { printf "%.1f", n ? 100 * c / n : 0 }' "$rec/errors")
      median=$(awk '{ print ($1 < 0 ? -$1 : $1) }' "$rec/errors" | sort -g | quantile 0.5)
      p95=$(awk '{ print ($1 < 0 ? -$1 : $1) }' "$rec/errors" | sort -g | quantile 0.95)
      signed=$(awk '{ print $1 }' "$rec/errors" | sort -g | quantile 0.5)
      bh=$(head -1 "$out/beads.csv")
      taken=$(tail -n +2 "$out/beads.csv" | cut -d, -f"$(col "$bh" previous_bead_side)" | paste -sd' ')
      label=$mode; [ "$mode" = auto ] && label="auto → $taken"
      printf '| %s | %d %% | %s | %s | %.3f | %.3f | %+.3f | %.1f | %s %% |\n' "$camera" \
        "$(awk -v s="$share" 'BEGIN { print int(100 * s + 0.5) }')" "$side" "$label" \
        "$median" "$p95" "$signed" "$(awk -v v="$valid" -v m="$measurable" 'BEGIN { print 100 * v / m }')" "$coverage"
    done
  done
done
