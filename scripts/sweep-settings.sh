#!/usr/bin/env bash
# Sensitivity of tracking to the key settings: each setting at 0.5x, 0.75x, 1x, 1.5x and 2x its
# default (the others at their defaults), replayed on each sequence; prints one Markdown table
# (rows: setting and factor; columns: each sequence's tracked frames and Sim(3) ATE).
#
#   scripts/sweep-settings.sh [--build DIR] [--out DIR] SEQUENCE_DIR...
#
# DIR defaults to build/release; the runs go to OUT (default: a temporary folder, removed).
# Runs one replay at a time under nice. The defaults are read from flyvo-replay
# --print-config, so the table follows the build.
set -euo pipefail
cd "$(dirname "$0")/.."

build=build/release
out=
while [[ ${1:-} == --* ]]; do
  case $1 in
    --build) build=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    *) echo "sweep-settings.sh: unknown option $1" >&2; exit 2 ;;
  esac
done
(($#)) || { echo "usage: scripts/sweep-settings.sh [--build DIR] [--out DIR] SEQUENCE_DIR..." >&2; exit 2; }
replay=$build/src/app/flyvo-replay/flyvo-replay
[[ -x $replay ]] || { echo "sweep-settings.sh: $replay not built" >&2; exit 1; }
if [[ -z $out ]]; then
  out=$(mktemp -d "${TMPDIR:-/tmp}/flyvo-sweep.XXXXXX")
  trap 'rm -rf "$out"' EXIT
fi
mkdir -p "$out"

# section.key of each swept setting, and whether it is an integer.
settings=(tracker.keyframe_distance_ratio tracker.seed_min_depth_ratio tracker.max_features
          initializer.min_median_disparity_px)
factors=(0.5 0.75 1 1.5 2)

config=$("$replay" --print-config)
default_of() {  # section.key -> the value --print-config shows
  local section=${1%%.*} key=${1#*.}
  awk -v s="$section" -v k="$key" '
    /^[^ #]/ { in_s = ($0 ~ "^" s ":") }
    in_s && $1 == k ":" { print $2; exit }' <<<"$config"
}

# One replay: prints "tracked% ATE" from the summary line.
run() {  # dataset yaml_file run_dir
  nice "$replay" --dataset "$1" --out "$3" --config "$2" >"$3.log" 2>&1 || true
  local line
  line=$(grep -E '^flyvo-replay: [0-9]+ frames' "$3.log" | tail -1)
  local pct ate
  pct=$(sed -nE 's/.*tracked \(([0-9.]+) %\).*/\1 %/p' <<<"$line")
  ate=$(sed -nE 's/.*ATE RMSE ([0-9.]+ m).*/\1/p' <<<"$line")
  echo "${pct:-?} | ${ate:-n/a}"
}

header="| setting | factor | value |"
rule="| --- | --- | --- |"
for d in "$@"; do
  header+=" $(basename "$d") tracked | ATE |"
  rule+=" --- | --- |"
done
echo "$header"
echo "$rule"
for s in "${settings[@]}"; do
  def=$(default_of "$s")
  [[ -n $def ]] || { echo "sweep-settings.sh: no default for $s in --print-config" >&2; exit 1; }
  for f in "${factors[@]}"; do
    if [[ $def =~ ^[0-9]+$ ]]; then
      value=$(awk -v d="$def" -v f="$f" 'BEGIN { printf "%d", d * f + 0.5 }')
    else
      value=$(awk -v d="$def" -v f="$f" 'BEGIN { printf "%.6g", d * f }')
    fi
    yaml=$out/${s}_$f.yaml
    printf '%s:\n  %s: %s\n' "${s%%.*}" "${s#*.}" "$value" >"$yaml"
    row="| \`$s\` | $f× | $value |"
    for d in "$@"; do
      row+=" $(run "$d" "$yaml" "$out/$(basename "$d")_${s}_$f") |"
    done
    echo "$row"
  done
done
