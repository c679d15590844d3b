#!/usr/bin/env bash
# Replays one short synthetic flight with two builds of flyvo-replay, the second one under an
# emulator, and fails unless the two trajectories agree to within 1 mm.
#   scripts/compare-replay.sh X86_APP_DIR ARM_APP_DIR EMULATOR [EMULATOR_ARGS...]
# X86_APP_DIR / ARM_APP_DIR are a build's src/app folder. The flight is rendered once, by the
# x86 flyvo-synth, so both replays read the same files. Work files go to FLYVO_COMPARE_DIR
# (default out/replay-x86-vs-aarch64).
#
# What is compared (all in metres, through the x86 run's Sim(3) scale to ground truth):
#   - the ARM trajectory against the x86 one pose by pose with no alignment (ATE RMSE and max);
#   - the two runs' own ATE RMSE against ground truth.
# Both must be <= 1e-3 m, and both runs must write the same number of poses.
set -euo pipefail
(($# >= 3)) || { echo "usage: $0 X86_APP_DIR ARM_APP_DIR EMULATOR [ARGS...]" >&2; exit 2; }
x86=$1 arm=$2
shift 2
emulator=("$@")
dir=${FLYVO_COMPARE_DIR:-out/replay-x86-vs-aarch64}
tolerance_m=1e-3
# Survey initialises at about frame 80; 4 s at 70 Hz leaves some 200 tracked frames.
duration_s=${FLYVO_COMPARE_DURATION:-4}

rm -rf "$dir"
mkdir -p "$dir"
"$x86/flyvo-synth/flyvo-synth" --scenario survey --seed 1 --duration "$duration_s" --out "$dir/flight" >"$dir/synth.log"
"$x86/flyvo-replay/flyvo-replay" --dataset "$dir/flight" --out "$dir/x86" | tee "$dir/x86.log"
"${emulator[@]}" "$arm/flyvo-replay/flyvo-replay" --dataset "$dir/flight" --out "$dir/arm" | tee "$dir/arm.log"

# A top-level number from a metrics.json written by flyvo-eval / flyvo-replay.
key() { sed -n "s/^  \"$2\": \([-0-9.eE+]*\),\{0,1\}$/\1/p" "$1" | head -1; }

poses_x86=$(grep -vc '^#' "$dir/x86/trajectory.tum" || true)
poses_arm=$(grep -vc '^#' "$dir/arm/trajectory.tum" || true)
"$x86/flyvo-eval/flyvo-eval" --estimate "$dir/arm/trajectory.tum" --groundtruth "$dir/x86/trajectory.tum" \
  --align none --out "$dir/diff" >"$dir/diff.log"

scale=$(key "$dir/x86/metrics.json" scale)
ate_x86=$(key "$dir/x86/metrics.json" ate_rmse_m)
ate_arm=$(key "$dir/arm/metrics.json" ate_rmse_m)
diff_rmse=$(key "$dir/diff/metrics.json" ate_rmse_m)
diff_max=$(key "$dir/diff/metrics.json" ate_max_m)
matched=$(key "$dir/diff/metrics.json" matched)
for v in scale ate_x86 ate_arm diff_rmse diff_max matched; do
  [[ -n ${!v} ]] || { echo "compare-replay: no value for $v in the metrics files under $dir" >&2; exit 1; }
done

awk -v s="$scale" -v ax="$ate_x86" -v aa="$ate_arm" -v r="$diff_rmse" -v m="$diff_max" \
    -v px="$poses_x86" -v pa="$poses_arm" -v n="$matched" -v tol="$tolerance_m" 'BEGIN {
  d = ax - aa; if (d < 0) d = -d
  printf "compare-replay: %d x86 poses, %d aarch64 poses, %d matched\n", px, pa, n
  printf "compare-replay: aarch64 vs x86 trajectory, no alignment: RMSE %.3g m, max %.3g m\n", r * s, m * s
  printf "compare-replay: ATE RMSE vs ground truth: x86 %.6f m, aarch64 %.6f m, difference %.3g m\n", ax, aa, d
  ok = (px == pa && n == px && px > 0 && r * s <= tol && m * s <= tol && d <= tol)
  printf "compare-replay: %s (tolerance %g m)\n", ok ? "MATCH" : "MISMATCH", tol
  exit ok ? 0 : 1
}'
