#!/usr/bin/env bash
# Builds the libFuzzer targets (preset fuzz, clang 14) and runs each for a given time.
#   tests/fuzz/run.sh [SECONDS_PER_TARGET=600] [TARGET...]     (targets: frame_parser line_parser ...)
#   tests/fuzz/run.sh 0 [TARGET...]   only prints the table of the last runs
# Environment: FUZZ_PARALLEL (targets at a time, default 2), FUZZ_NICE (default 19), FUZZ_BUILD=0 to
# run the executables already built.
# New interesting inputs go to build/fuzz/corpus/<target>/ (the committed seeds in tests/fuzz/corpus/
# are read, not written); crashes, leaks and timeouts to build/fuzz/artifacts/<target>/; the log of
# each run to build/fuzz/logs/<target>.log, and a summary table (executions, coverage, findings) is
# printed at the end. Copy a crash input into tests/fuzz/corpus/<target>/ once it is fixed: the test
# suite replays every seed (ctest -L fuzz).
set -euo pipefail
cd "$(dirname "$0")/../.."
seconds=${1:-600}
shift || true
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  targets=(frame_parser line_parser import silo_config calibration_record results liggghts_dump)
fi
parallel=${FUZZ_PARALLEL:-2}
nice_level=${FUZZ_NICE:-19}
build=build/fuzz

if [ "$seconds" != 0 ] && [ "${FUZZ_BUILD:-1}" != 0 ]; then
  cmake --preset fuzz > /dev/null
  cmake --build "$build" -j2 --target "${targets[@]/#/fuzz_}"
fi

extra_seeds() {  # the small real third-party files of data_samples/imports
  case $1 in
    import) echo data_samples/imports/dropletdetective; echo data_samples/imports/dem_engine_digitized ;;
  esac
  return 0
}

# results: a damaged size can make HDF5 ask for gigabytes. In a release build the reader's check
# process (core/src/detail/read_check.hpp) has an address-space limit, so HDF5's malloc fails and the
# file is refused at once; the sanitizers get no such limit. So here ASan itself refuses single
# allocations above 1 GB (malloc returns NULL, which HDF5 reports as an error, as with the limit),
# and libFuzzer's own malloc limit, which would report the check process's allocation as an
# out-of-memory finding of the parent's input, is lifted. The parent stays under -rss_limit_mb.
malloc_limit() {
  [ "$1" = results ] && echo "-malloc_limit_mb=65536"
  return 0
}
asan_options() {
  [ "$1" = results ] && echo "allocator_may_return_null=1:max_allocation_size_mb=1024"
  return 0
}

run_one() {
  local t=$1
  mkdir -p "$build/corpus/$t" "$build/artifacts/$t" "$build/logs"
  rm -f "$build/logs/$t.cpu"
  # -rss_limit_mb: a parser must not need more than 1 GB for an input of at most 64 kB.
  # Leaks inside libhdf5 on damaged files are HDF5's (tests/fuzz/lsan.supp); the CPU time of the
  # run is appended to its log ("cpu_seconds: user sys").
  ASAN_OPTIONS=$(asan_options "$t") LSAN_OPTIONS=suppressions=$PWD/tests/fuzz/lsan.supp /usr/bin/time -f 'cpu_seconds: %U %S' -a -o "$build/logs/$t.cpu" \
  nice -n "$nice_level" "$build/tests/fuzz/fuzz_$t" "$build/corpus/$t" tests/fuzz/corpus/"$t" $(extra_seeds "$t") \
    -max_total_time="$seconds" -max_len=65536 -timeout=60 -rss_limit_mb=1024 $(malloc_limit "$t") -print_final_stats=1 \
    -artifact_prefix="$build/artifacts/$t/" > "$build/logs/$t.log" 2>&1 || true
}

running=0
for t in "${targets[@]}"; do
  [ "$seconds" = 0 ] && break
  run_one "$t" &
  running=$((running + 1))
  if [ "$running" -ge "$parallel" ]; then
    wait -n || true
    running=$((running - 1))
  fi
done
wait

printf '%-20s %8s %8s %12s %8s %6s %6s %7s %8s %s\n' target seconds cpu_s executions exec/s cov ft corpus rss_mb findings
for t in "${targets[@]}"; do
  log="$build/logs/$t.log"
  stat() { awk -v k="stat::$1:" '$1 == k {v = $2} END {print v}' "$log"; }
  execs=$(stat number_of_executed_units)
  rate=$(stat average_exec_per_sec)
  rss=$(stat peak_rss_mb)
  secs=$(awk '/^Done [0-9]+ runs in/ {v = $5} END {print v}' "$log")
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | awk '{print $2}')
  ft=$(grep -o 'ft: [0-9]*' "$log" | tail -1 | awk '{print $2}')
  corpus=$(find "$build/corpus/$t" -type f | wc -l)
  findings=$(find "$build/artifacts/$t" -type f | wc -l)
  cpu=$(awk '/^cpu_seconds:/ {v = $2 + $3} END {print v}' "$build/logs/$t.cpu" 2>/dev/null)
  printf '%-20s %8s %8s %12s %8s %6s %6s %7s %8s %s\n' "$t" "${secs:-?}" "${cpu:-?}" "${execs:-?}" "${rate:-?}" "${cov:-?}" "${ft:-?}" \
    "$corpus" "${rss:-?}" "$findings"
done
