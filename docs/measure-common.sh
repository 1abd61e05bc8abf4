# Shared by the measurement scripts that read CSVs (sourced, not run): builds the binary,
# sets `bin` and a scratch folder `work` removed on exit, and defines the CSV helpers.
cargo build --release -q
bin=target/release/beadscope
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# The column of `name` in the CSV header line `header`.
col() { echo "$1" | tr ',' '\n' | grep -nx "$2" | cut -d: -f1; }
# Sorted list on stdin: the value at quantile $1.
quantile() { awk -v p="$1" '{ v[NR] = $1 } END { i = int(p * (NR - 1)) + 1; print (NR ? v[i] : "nan") }'; }
