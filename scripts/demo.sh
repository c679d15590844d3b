#!/usr/bin/env bash
# The main job on the built-in default: sets up the machine, builds flyvo (Release), renders
# the synthetic Mars-terrain `survey` flight (seed 1, 64 s at 70 Hz) once, replays it through
# the VO and scores it against the exact ground truth.
#   scripts/demo.sh [extra flyvo-replay options]
# Output: runs/demo/{trajectory.tum,metrics.json,errors.csv,trajectory.png}
set -euo pipefail
cd "$(dirname "$0")/.."

bash scripts/setup.sh
cmake --preset release >/dev/null
cmake --build --preset release -j "$(nproc)" --target flyvo-synth flyvo-replay

bin=build/release/src/app
flight=runs/survey_seed1
if [[ ! -f $flight/.complete ]]; then
  rm -rf "$flight"
  "$bin/flyvo-synth/flyvo-synth" --scenario survey --seed 1 --out "$flight"
  touch "$flight/.complete"
fi
"$bin/flyvo-replay/flyvo-replay" --dataset "$flight" --out runs/demo "$@"
