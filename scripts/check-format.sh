#!/usr/bin/env bash
# Fails if a C++ file of the project is not formatted by .clang-format (Debian 12's clang-format).
#   scripts/check-format.sh          # every tracked C++ file
#   scripts/check-format.sh --fix    # format them in place
set -euo pipefail
cd "$(dirname "$0")/.."
mapfile -t files < <(git ls-files '*.cpp' '*.h' '*.c' '*.inc')
if [[ ${1:-} == --fix ]]; then
  clang-format -i "${files[@]}"
  exit 0
fi
clang-format --dry-run -Werror "${files[@]}"
echo "check-format: ${#files[@]} files formatted as .clang-format says"
