#!/usr/bin/env bash
# Measures how honest each reading's uncertainty is: on the recordings `beadscope synth`
# renders for each case, measured with the config synth writes plus the `[subpixel]` keys of
# each column (the defaults; gradient edges with `model_term = "fit"`; `edge = "toe"`), the
# share of the valid measurable frames whose |width error| lies within twice the row's
# `width_u_mm` (at the row's own px-to-mm scale, as `beadscope demo` counts it). Output: the
# lines of docs/accuracy.md's table "Uncertainty". Run from the repository root; needs awk and
# sort.
set -euo pipefail
# shellcheck source=docs/measure-common.sh
. "$(dirname "$0")/measure-common.sh"
# Measures recording $1 with the extra config lines $2; prints "median signed median_u coverage".
measured() {
  local rec=$1 extra=$2 out cfg th wh
  out=$(mktemp -d "$work/out.XXXX")
  cfg="$out/config.toml"
  { cat "$rec/config.toml"; printf '\n%b' "$extra"; } > "$cfg"
  $bin measure "$rec/frames" --config "$cfg" --out "$out" -q > /dev/null
  th=$(head -1 "$rec/truth.csv"); wh=$(head -1 "$out/width.csv")
  # Per valid measurable frame: signed error (px) and u (px).
  paste -d'|' <(tail -n +2 "$rec/truth.csv") <(tail -n +2 "$out/width.csv") | awk -F'|' \
    -v tm="$(col "$th" measurable)" -v tw="$(col "$th" width_px)" -v wv="$(col "$wh" valid)" \
    -v ww="$(col "$wh" width_px)" -v wm="$(col "$wh" width_mm)" -v wu="$(col "$wh" width_u_mm)" '
    { split($1, t, ","); split($2, w, ",")
      if (t[tm] == 1 && w[wv] == 1 && w[ww] != "" && w[wu] != "" && w[ww] > 0) {
        print w[ww] - t[tw], w[wu] / (w[wm] / w[ww]) } }' > "$out/e"
  local median signed u cov
  median=$(awk '{ print ($1 < 0 ? -$1 : $1) }' "$out/e" | sort -g | quantile 0.5)
  signed=$(awk '{ print $1 }' "$out/e" | sort -g | quantile 0.5)
  u=$(awk '{ print $2 }' "$out/e" | sort -g | quantile 0.5)
  cov=$(awk '{ a = ($1 < 0 ? -$1 : $1); n++; if (a <= 2 * $2) c++ } END { printf "%.1f", n ? 100 * c / n : 0 }' "$out/e")
  printf '%.3f %+.3f %.3f %s' "$median" "$signed" "$u" "$cov"
}
cases=(
  "--camera xiris --seed 1"
  "--camera xiris --seed 2"
  "--camera nit --frames 400 --seed 3"
  "--camera xiris --earlier-bead 0.6 --previous-side right --frames 60 --seed 3"
  "--camera xiris --earlier-bead 1.0 --frames 60 --seed 3"
  "--camera xiris --edge-blur-px 3 --image-lag 0.3 --frames 60 --seed 3"
  "--camera xiris --edge-rounding 0.5 --edge-blur-px 1.5 --frames 60 --seed 3"
)
i=0
for case in "${cases[@]}"; do
  i=$((i + 1))
  rec="$work/rec$i"
  # shellcheck disable=SC2086 # the case is a list of flags
  $bin synth "$rec" $case --step-width-mm 7.5 > /dev/null
  read -r gm gs gu gc <<< "$(measured "$rec" "")"
  read -r _ _ fu fc <<< "$(measured "$rec" '[subpixel]\nmodel_term = "fit"\n')"
  read -r tm ts tu tc <<< "$(measured "$rec" '[subpixel]\nedge = "toe"\n')"
  echo "| \`$case\` | $gm | $gs | $gu | $gc % | $fu | $fc % | $tm | $ts | $tu | $tc % |"
done
