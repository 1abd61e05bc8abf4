#!/usr/bin/env bash
# Runs fuzz targets one at a time at the lowest priority, each for SECONDS, from seeds made by
# make_seeds.py, and prints per target: executions, exec/s and whether it crashed.
#
# Usage, from the repository root:  fuzz/run.sh SECONDS [TARGET...]   (all targets by default)
# RUNS=N stops each target after N executions (SECONDS still caps it; 0 = no time cap);
# BUILD_FLAGS adds flags to `cargo fuzz build` (e.g. --no-trace-compares: faster, coarser).
# TMPDIR is /dev/shm unless set (the scratch files of the readers that take a path).
# A crash leaves its input in fuzz/artifacts/TARGET/ and the log in fuzz/logs/TARGET.log;
# replay it with  fuzz/target/x86_64-unknown-linux-gnu/release/TARGET fuzz/artifacts/TARGET/crash-…
set -u
cd "$(dirname "$0")"
# The bag and MCAP targets write each input to a scratch file in the temporary folder: in
# memory (/dev/shm) they run about six times as fast as on a disk.
if [ -z "${TMPDIR:-}" ] && [ -d /dev/shm ] && [ -w /dev/shm ]; then
    export TMPDIR=/dev/shm
fi
seconds=${1:?usage: fuzz/run.sh SECONDS [TARGET...]}
shift
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
    targets=(config joints_plain joints_rostopic timestamps macrograph planned_path observations
             wire_angles profile ros1_bag mcap decode_pipeline)
fi
python3 make_seeds.py
# shellcheck disable=SC2086
RUSTC_BOOTSTRAP=1 nice -n 19 cargo fuzz build -s none -O ${BUILD_FLAGS:-} >/dev/null 2>&1 || { echo "cargo fuzz build -s none -O failed"; exit 2; }
mkdir -p logs
for t in "${targets[@]}"; do
    mkdir -p "artifacts/$t"
    # The binary `cargo fuzz run -s none -O TARGET` runs, started directly so that a source
    # edited meanwhile does not rebuild at the lowest priority.
    mkdir -p "corpus/$t"
    nice -n 19 target/x86_64-unknown-linux-gnu/release/"$t" -artifact_prefix="artifacts/$t/" \
        -max_total_time="$seconds" -runs="${RUNS:--1}" -print_final_stats=1 "corpus/$t" >"logs/$t.log" 2>&1
    rc=$?
    runs=$(grep -o 'stat::number_of_executed_units: [0-9]*' "logs/$t.log" | grep -o '[0-9]*$')
    rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "logs/$t.log" | grep -o '[0-9]*$')
    if [ $rc -eq 0 ]; then status="no crash"; else status="CRASH (exit $rc): see logs/$t.log"; fi
    echo "$t: ${runs:-?} executions (${rate:-?} exec/s), $status"
done
