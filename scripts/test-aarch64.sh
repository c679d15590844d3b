#!/usr/bin/env bash
# The aarch64 stage of CI: prepares the arm64 sysroot, cross-builds flyvo for a Cortex-A72,
# runs the tests that exercise ARM-specific code under qemu-aarch64, then checks that
# flyvo-replay built for ARM gives the x86 build's trajectory on a short synthetic flight.
#   scripts/test-aarch64.sh                  # preset "aarch64" (CI=true: "aarch64-ci", -Werror)
#   FLYVO_NATIVE_BUILD=build/release scripts/test-aarch64.sh   # x86 build to compare against
#   FLYVO_QEMU_ALL=1 scripts/test-aarch64.sh  # every test under qemu, the heavy flights included
# Under qemu run the unit, data and hal tests (the SIMD kernels against their references, the
# ORB bit hash, the rings' memory ordering, the readers) and the fixed-memory check
# (PipelineLongRun), but not the end-to-end flights (labels pipeline and integration) nor the
# unit suites that spend their time rendering a scene (FLYVO_QEMU_EXCLUDE): those run natively
# in the x86 stage, and on ARM the whole odometry is checked end to end by the replay match,
# which compares the ARM trajectory with the x86 one pose by pose. docs/arm.md says why.
# The x86 binaries come from FLYVO_NATIVE_BUILD (default: the build scripts/test.sh made); when
# they are missing, only flyvo-synth, flyvo-replay and flyvo-eval are built there.
set -euo pipefail
cd "$(dirname "$0")/.."

ci=$([[ ${CI:-} == true ]] && echo true || echo false)
preset=$($ci && echo aarch64-ci || echo aarch64)
native_preset=$($ci && echo ci || echo release)
native_build=${FLYVO_NATIVE_BUILD:-build/$native_preset}
build=build/$preset

stage_start=$SECONDS
summary=()
stage() {  # prints how long the previous stage took, then names the next one
  local now=$SECONDS
  if [[ -n ${stage_name:-} ]]; then
    echo "test-aarch64: $stage_name took $((now - stage_start)) s"
    summary+=("$(printf '%6d s  %s' $((now - stage_start)) "$stage_name")")
  fi
  stage_name=$1
  stage_start=$now
  [[ -n $stage_name ]] && echo "test-aarch64: == $stage_name"
  return 0
}

stage "sysroot"
bash scripts/setup.sh  # the host tools and the x86 build's packages (does nothing when present)
bash scripts/setup-aarch64.sh

stage "cross-build ($preset)"
cmake --preset "$preset"
cmake --build --preset "$preset" -j "$(nproc)"
file "$build/src/app/flyvo-replay/flyvo-replay"

stage "tests under qemu-aarch64"
# The junit file keeps each test's emulated time, for finding the heavy ones.
# Wall time depends on the machine's load; the CPU seconds (of ctest and every emulated test,
# over the -j of the preset) are what another 2-core machine would need, give or take.
TIMEFORMAT="test-aarch64: ctest under qemu: wall %0R s, CPU %0U s user + %0S s system"
qemu_exclude=${FLYVO_QEMU_EXCLUDE:-'(^|/)(Synth[A-Za-z]*|InitializerImages|InitializerRealData|SparseAlign[A-Za-z]*Scene|MappingSeedStore[A-Za-z]*|MappingEpipolar|RelocData)\.'}
if [[ ${FLYVO_QEMU_ALL:-0} == 1 ]]; then
  selection=()
else
  # ctest cannot OR a label exclusion with a name: PipelineLongRun is added by name below.
  selection=(-LE 'pipeline|integration' -E "$qemu_exclude")
fi
rm -f "$build"/ctest-junit*.xml
time ctest --preset "$preset" --output-junit ctest-junit.xml "${selection[@]}"
count=$(ctest --test-dir "$build" -N "${selection[@]}" | sed -n 's/^Total Tests: *//p')
if [[ ${FLYVO_QEMU_ALL:-0} != 1 ]]; then
  time ctest --preset "$preset" --output-junit ctest-junit-longrun.xml -R '^PipelineLongRun\.'
  count=$((count + $(ctest --test-dir "$build" -N -R '^PipelineLongRun\.' | sed -n 's/^Total Tests: *//p')))
fi
total=$(ctest --test-dir "$build" -N | sed -n 's/^Total Tests: *//p')
echo "test-aarch64: $count of $total tests passed under qemu-aarch64 (the rest run natively); the slowest:"
# One <testcase name=".." ... time="seconds"> per test in the junit file. awk, not head, keeps
# the first ten: head would close the pipe early, and sort's SIGPIPE fails the stage (pipefail).
cat "$build"/ctest-junit*.xml | sed -n 's/.*<testcase name="\([^"]*\)".* time="\([0-9.]*\)".*/\2 \1/p' |
  sort -rn | awk 'NR <= 10 { printf "  %7.1f s  %s\n", $1, $2 }'

stage "x86 vs aarch64 replay"
for exe in flyvo-synth flyvo-replay flyvo-eval; do
  if [[ ! -x $native_build/src/app/$exe/$exe ]]; then
    echo "test-aarch64: no x86 $exe in $native_build; building it"
    [[ -f $native_build/CMakeCache.txt ]] || cmake --preset "$native_preset"
    cmake --build "$native_build" -j "$(nproc)" --target flyvo-synth flyvo-replay flyvo-eval
    break
  fi
done
sysroot=$(sed -n 's/^FLYVO_SYSROOT:PATH=//p' "$build/CMakeCache.txt")
emulator=(qemu-aarch64 -L "$sysroot")
bash scripts/compare-replay.sh "$native_build/src/app" "$build/src/app" "${emulator[@]}"

stage ""
echo "test-aarch64: stage times"
printf '%s\n' "${summary[@]}"
