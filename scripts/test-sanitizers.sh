#!/usr/bin/env bash
# Builds and tests flyvo under the sanitizers, then prints what ran:
#   debug preset: ASan + UBSan (GCC, -fno-sanitize-recover), the whole suite, leaks checked;
#   fuzz preset:  ASan + UBSan (clang, with libFuzzer's instrumentation): the unit suite (labels
#                 unit and data), then each fuzz harness on its corpus and for 20 s (label fuzz);
#   tsan preset:  ThreadSanitizer, every threaded test (rings, perf counters, the pipeline and
#                 its long run, the synthetic renderer's worker threads, the flyvo binary, the
#                 Aravis backend).
#   scripts/test-sanitizers.sh                 # debug and tsan
#   scripts/test-sanitizers.sh ci              # CI's: fuzz and tsan
#   scripts/test-sanitizers.sh debug           # one of them
#   FLYVO_TSAN_TESTS='Pipeline' scripts/test-sanitizers.sh tsan   # another ctest -R for tsan
#   (FLYVO_TSAN_TARGETS: the targets the tsan build compiles, the ones those tests need)
#   FLYVO_FUZZ_LABELS='fuzz' scripts/test-sanitizers.sh fuzz     # another ctest -L for fuzz
# JOBS (default 2) sets the build and ctest parallelism; FLYVO_{ASAN,UBSAN,TSAN}_OPTIONS replace
# the default sanitizer options. Exits non-zero if any test failed or any report was written.
set -uo pipefail
cd "$(dirname "$0")/.."

jobs=${JOBS:-2}
tsan_tests=${FLYVO_TSAN_TESTS:-'SpscRing|LatestWins|Perf|AllocCounter|Pipeline|FlyvoBinary|FlyvoAravis|Aravis|SynthTerrain.GenerationDoesNotDependOnThreadCount|SynthSequence.BytesDoNotDependOnThreadCount|SynthSequence.ManyWorkersManyFramesMatchOneWorker'}
# What the tsan filter runs, so the tsan build compiles only those (the rest of the suite is
# single-threaded and runs under ASan/UBSan).
tsan_targets=${FLYVO_TSAN_TARGETS:-'test_core_rt test_pipeline test_synth test_app_binary test_app_aravis test_hal_aravis test_hal_aravis_gv flyvo'}
fuzz_labels=${FLYVO_FUZZ_LABELS:-'unit|data|fuzz'}
presets=("$@")
[[ ${#presets[@]} -eq 0 ]] && presets=(debug tsan)
[[ ${presets[*]} == ci ]] && presets=(fuzz tsan)

# A finding stops the process with a non-zero status, so ctest counts it as a failure. Reports
# also go to files (log_path): a finding in a child process whose status a test does not check
# (a tool run by a test) is still counted.
# run_timed FILE CMD...: CMD's wall, user and system seconds into FILE (package `time`).
run_timed() {
  local out=$1
  shift
  if [[ -x /usr/bin/time ]]; then /usr/bin/time -f '%e %U %S' -o "$out" "$@"; else "$@"; fi
}
summary=()
status=0
for preset in "${presets[@]}"; do
  case $preset in
    debug) filter=(); targets=() ;;
    fuzz) filter=(-L "$fuzz_labels"); targets=() ;;
    tsan) filter=(-R "$tsan_tests"); read -ra targets <<< "$tsan_targets"; targets=(--target "${targets[@]}") ;;
    *) echo "test-sanitizers.sh: unknown preset '$preset' (debug, fuzz, tsan or ci)" >&2; exit 2 ;;
  esac
  dir=build/$preset
  reports=$PWD/$dir/sanitizer-reports
  log=$dir/sanitizer-ctest.log
  rm -rf "$reports"
  mkdir -p "$reports"
  export ASAN_OPTIONS=${FLYVO_ASAN_OPTIONS:-detect_leaks=1:halt_on_error=1:abort_on_error=0:check_initialization_order=1}:log_path=$reports/asan
  export UBSAN_OPTIONS=${FLYVO_UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}:log_path=$reports/ubsan
  # scripts/tsan-suppressions.txt says why each entry is there.
  export TSAN_OPTIONS=${FLYVO_TSAN_OPTIONS:-halt_on_error=1:second_deadlock_stack=1:suppressions=$PWD/scripts/tsan-suppressions.txt}:log_path=$reports/tsan
  start=$(date +%s)
  if ! cmake --preset "$preset" >/dev/null || ! run_timed "$dir/sanitizer-build.time" cmake --build --preset "$preset" -j "$jobs" "${targets[@]}"; then
    summary+=("$preset: configure or build failed")
    status=1
    continue
  fi
  built=$(date +%s)
  run_timed "$dir/sanitizer-ctest.time" ctest --preset "$preset" -j "$jobs" "${filter[@]}" 2>&1 | tee "$log"
  rc=${PIPESTATUS[0]}
  [[ $rc -ne 0 ]] && status=1
  end=$(date +%s)
  counts=$(grep -E 'tests passed, [0-9]+ tests? failed out of [0-9]+' "$log" | tail -1)
  [[ -z $counts ]] && counts="no tests ran"
  cpu=""
  if [[ -s $dir/sanitizer-ctest.time ]]; then
    read -r wall user sys < <(tail -1 "$dir/sanitizer-ctest.time")
    cpu=", CPU $(awk -v u="$user" -v s="$sys" 'BEGIN { printf "%.0f", u + s }') s"
  fi
  found=$(find "$reports" -type f | wc -l)
  [[ $found -ne 0 ]] && status=1
  summary+=("$preset: $counts; sanitizer reports: $found; build $((built - start)) s, tests $((end - built)) s wall$cpu (log: $log)")
  for f in $(find "$reports" -type f | sort); do
    summary+=("  $f: $(grep -m1 -E 'ERROR|WARNING|runtime error' "$f")")
  done
done

echo
echo "== sanitizer summary =="
printf '%s\n' "${summary[@]}"
exit $status
