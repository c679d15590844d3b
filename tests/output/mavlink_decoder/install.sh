#!/usr/bin/env bash
# Installs the independent MAVLink decoder's npm packages into this folder (node_modules/ is
# git-ignored). Idempotent: does nothing when the installed tree already matches the lock file.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$here"
if ! command -v npm >/dev/null 2>&1; then
  echo "mavlink_decoder/install.sh: npm not found (apt-get install nodejs npm)" >&2
  exit 1
fi
stamp="node_modules/.flyvo-lock-sha256"
want="$(sha256sum package-lock.json | cut -d' ' -f1)"
if [[ -f "$stamp" && "$(cat "$stamp")" == "$want" && -f node_modules/node-mavlink/package.json ]]; then
  echo "mavlink_decoder: node modules up to date"
  exit 0
fi
npm ci --no-audit --no-fund --ignore-scripts
echo "$want" > "$stamp"
node -e "require('node-mavlink')" && echo "mavlink_decoder: node-mavlink installed"
