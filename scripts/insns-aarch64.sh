#!/usr/bin/env bash
# Guest instructions per frame of bench_tracker's TrackerReplay (300 rendered frames through the
# tracker, ground-truth depth), counted by QEMU with scripts/qemu-insn-count.c: for the aarch64
# build under qemu-aarch64 and, counted the same way, for an x86-64 build under qemu-x86_64.
# Each count is the difference between the 3-iteration and the 1-iteration benchmark, so the
# start-up, the sequence cache and the exit cancel out; what is left is 2 x 300 frames of
# Tracker::processFrame plus the benchmark's per-frame bookkeeping and keyframe work, so it is
# a little above callgrind-stages.sh's sum of the tracking stages.
#   scripts/insns-aarch64.sh [ARM_BUILD] [X86_BUILD]    default build/aarch64 build/release
# A missing x86 bench_tracker only skips the x86 line.
set -euo pipefail
cd "$(dirname "$0")/.."
arm=${1:-build/aarch64}
x86=${2:-build/release}
frames=300  # kFrames in bench/tracker/bench_tracker.cpp

work=$(mktemp -d "${TMPDIR:-/tmp}/flyvo-insns.XXXXXX")
trap 'rm -rf "$work"' EXIT
gcc -O2 -shared -fPIC -Wall -Wextra -o "$work/qemu-insn-count.so" scripts/qemu-insn-count.c

count() {  # count LABEL EMULATOR... BENCH: prints instructions per frame
  local label=$1
  shift
  local bench=${*: -1}
  [[ -x $bench ]] || { echo "insns: no $bench (build its bench_tracker target)" >&2; return 1; }
  mkdir -p "$work/$label"
  # The benchmarks are named TrackerReplay/iterations:3 and TrackerReplay/iterations:1/iterations:1.
  local filter=('TrackerReplay/iterations:1/' 'TrackerReplay/iterations:3$')
  # The first run renders the frame cache; the two counted runs read it.
  TMPDIR=$work/$label "$@" --benchmark_filter="${filter[0]}" >/dev/null 2>&1
  local n=()
  for f in "${filter[@]}"; do
    n+=("$(TMPDIR=$work/$label "${@:1:$#-1}" -plugin "$work/qemu-insn-count.so" -d plugin "$bench" \
            --benchmark_filter="$f" 2>&1 >/dev/null | sed -n 's/^qemu-insn-count: \([0-9]*\) instructions$/\1/p')")
  done
  [[ -n ${n[0]} && -n ${n[1]} ]] || { echo "insns: $label: no count from the plugin" >&2; return 1; }
  awk -v a="${n[0]}" -v b="${n[1]}" -v f="$frames" -v l="$label" 'BEGIN {
    printf "insns: %s: %.0f (1 iteration), %.0f (3), %.2f M instructions per frame\n", l, a, b, (b - a) / (2 * f) / 1e6
  }'
}

sysroot=$(sed -n 's/^FLYVO_SYSROOT:PATH=//p' "$arm/CMakeCache.txt")
count aarch64 qemu-aarch64 -L "$sysroot" "$arm/bench/tracker/bench_tracker"
count x86-64 qemu-x86_64 "$x86/bench/tracker/bench_tracker" || true
