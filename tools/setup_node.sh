#!/usr/bin/env bash
# Install the TypeScript bag verifier's pinned npm packages (tools/ts-verify/package-lock.json) into
# tools/ts-verify/node_modules with `npm ci`. Idempotent: does nothing when node_modules already
# matches the lock file. Needs Node.js >= 20 and npm on PATH.
set -euo pipefail
dir="$(cd "$(dirname "$0")/ts-verify" && pwd)"
command -v node >/dev/null && command -v npm >/dev/null || {
  echo "setup_node: Node.js >= 20 and npm are required for the TypeScript bag verifier" >&2; exit 1; }
major="$(node -p 'process.versions.node.split(".")[0]')"
[ "$major" -ge 20 ] || { echo "setup_node: Node.js >= 20 is required, found $(node --version)" >&2; exit 1; }
stamp="$dir/node_modules/.grstab-lock.sha256"
want="$(sha256sum "$dir/package-lock.json" | cut -d' ' -f1)"
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
  exit 0
fi
(cd "$dir" && npm ci --ignore-scripts --no-audit --no-fund --loglevel=error)
echo "$want" > "$stamp"
