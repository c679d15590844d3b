#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine, builds flyvo (Release) and runs every test with ctest.
#   scripts/test.sh            # preset "release"
#   FLYVO_PRESET=debug scripts/test.sh   # ASan + UBSan
# CI=true selects the "ci" preset, which adds -Werror.
set -euo pipefail
cd "$(dirname "$0")/.."

bash scripts/setup.sh
preset=${FLYVO_PRESET:-$([[ ${CI:-} == true ]] && echo ci || echo release)}
cmake --preset "$preset"
cmake --build --preset "$preset" -j "$(nproc)"
ctest --preset "$preset"
