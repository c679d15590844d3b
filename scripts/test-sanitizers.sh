#!/usr/bin/env bash
# Builds and tests flyvo under the sanitizers, then prints what ran:
#   debug preset: ASan + UBSan (-fno-sanitize-recover), the whole suite, leaks checked;
#   tsan preset:  ThreadSanitizer, every threaded test (rings, perf counters, the pipeline and
#                 its long run, the flyvo binary, the Aravis backend).
#   scripts/test-sanitizers.sh                 # both
#   scripts/test-sanitizers.sh debug           # one of them
#   FLYVO_TSAN_TESTS='Pipeline' scripts/test-sanitizers.sh tsan   # another ctest -R for tsan
# JOBS (default 2) sets the build and ctest parallelism. Exits non-zero if any run failed.
set -uo pipefail
cd "$(dirname "$0")/.."

jobs=${JOBS:-2}
tsan_tests=${FLYVO_TSAN_TESTS:-'SpscRing|LatestWins|SlotPool|Perf|AllocCounter|Pipeline|FlyvoBinary|FlyvoAravis|Aravis'}
presets=("$@")
[[ ${#presets[@]} -eq 0 ]] && presets=(debug tsan)

# A finding stops the process with a non-zero status, so ctest counts it as a failure.
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:halt_on_error=1:abort_on_error=0:check_initialization_order=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}
export TSAN_OPTIONS=${TSAN_OPTIONS:-halt_on_error=1:second_deadlock_stack=1}

summary=()
status=0
for preset in "${presets[@]}"; do
  case $preset in
    debug) filter=() ;;
    tsan) filter=(-R "$tsan_tests") ;;
    *) echo "test-sanitizers.sh: unknown preset '$preset' (debug or tsan)" >&2; exit 2 ;;
  esac
  log=build/$preset/sanitizer-ctest.log
  start=$(date +%s)
  if ! cmake --preset "$preset" >/dev/null || ! cmake --build --preset "$preset" -j "$jobs"; then
    summary+=("$preset: configure or build failed")
    status=1
    continue
  fi
  built=$(date +%s)
  ctest --preset "$preset" -j "$jobs" "${filter[@]}" 2>&1 | tee "$log"
  rc=${PIPESTATUS[0]}
  [[ $rc -ne 0 ]] && status=1
  end=$(date +%s)
  counts=$(grep -E 'tests passed, [0-9]+ tests? failed out of [0-9]+' "$log" | tail -1)
  [[ -z $counts ]] && counts="no tests ran"
  summary+=("$preset: $counts; build $((built - start)) s, tests $((end - built)) s (log: $log)")
done

echo
echo "== sanitizer summary =="
printf '%s\n' "${summary[@]}"
exit $status
