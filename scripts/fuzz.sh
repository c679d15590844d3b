#!/usr/bin/env bash
# Fuzzes each libFuzzer harness of tests/fuzz (preset "fuzz": clang, ASan + UBSan) for SECONDS
# (default 600), starting from its seed corpus, and prints each one's executions.
#   scripts/fuzz.sh                      # every harness, 10 minutes each
#   scripts/fuzz.sh 60 fuzz_config       # one harness, one minute
#   FLYVO_FUZZ_PARALLEL=2 scripts/fuzz.sh   # two harnesses at a time
# New inputs go to build/fuzz/found/<harness>/ (reused by the next run), a crashing, leaking or
# timing-out input to build/fuzz/artifacts/<harness>/, the log to build/fuzz/logs/<harness>.log.
# Exits non-zero if any harness found something. CI fuzzes each one for 20 s through ctest
# (ctest --preset fuzz: the corpus replay and the short run, tests/fuzz/CMakeLists.txt).
set -uo pipefail
cd "$(dirname "$0")/.."

seconds=${1:-600}
shift || true
harnesses=("$@")
if [[ ${#harnesses[@]} -eq 0 ]]; then
  harnesses=()
  for f in tests/fuzz/fuzz_*.cpp; do harnesses+=("$(basename "$f" .cpp)"); done
fi
parallel=${FLYVO_FUZZ_PARALLEL:-1}
build=build/fuzz

cmake --preset fuzz >/dev/null || exit 1
cmake --build --preset fuzz -j "${JOBS:-2}" --target "${harnesses[@]}" || exit 1
mkdir -p "$build/tmp" "$build/logs"

# fuzz_one HARNESS: fuzzes it; its log holds libFuzzer's final statistics.
fuzz_one() {
  local h=$1
  mkdir -p "$build/found/$h" "$build/artifacts/$h"
  TMPDIR=$PWD/$build/tmp "$build/tests/fuzz/$h" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
    -print_final_stats=1 -artifact_prefix="$PWD/$build/artifacts/$h/" \
    "$build/found/$h" "tests/fuzz/corpus/$h" > "$build/logs/$h.log" 2>&1
}

declare -A pids
for h in "${harnesses[@]}"; do
  while (($(jobs -rp | wc -l) >= parallel)); do wait -n; done
  echo "fuzz: $h for $seconds s (log: $build/logs/$h.log)"
  fuzz_one "$h" &
  pids[$h]=$!
done

status=0
printf '\n%-18s %8s %14s %10s  %s\n' harness seconds executions exec/s result
for h in "${harnesses[@]}"; do
  rc=0
  wait "${pids[$h]}" || rc=$?
  log=$build/logs/$h.log
  runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  took=$(sed -n 's/^Done [0-9]* runs in \([0-9]*\) second.*/\1/p' "$log" | tail -1)
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)
  if [[ $rc -eq 0 ]]; then
    result=ok
  else
    result="FOUND (exit $rc): $(grep -m1 -E 'ERROR|runtime error|WARNING' "$log")"
    status=1
  fi
  printf '%-18s %8s %14s %10s  %s\n' "$h" "${took:-?}" "${runs:-?}" "${rate:-?}" "$result"
done
exit $status
