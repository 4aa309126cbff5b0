#!/usr/bin/env bash
# Peak memory against the number of passes: renders the default scene for 10
# and for 1000 passes (more with PASSES=...) and prints each run's peak RSS
# (GNU time's %M) and their ratio. Flat memory means a ratio near 1.
set -euo pipefail
cd "$(dirname "$0")/.."
[ -x target/release/simppm ] || cargo build --release --locked -p simppm
command -v /usr/bin/time >/dev/null || { apt-get update -q && apt-get install -y -q time; }
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
peak() {
  /usr/bin/time -f %M -o "$dir/rss" target/release/simppm render --passes "$1" --out "$dir/m.exr" 2>/dev/null
  cat "$dir/rss"
}
short=$(peak 10)
long=$(peak "${PASSES:-1000}")
echo "peak RSS after 10 passes: $short KiB; after ${PASSES:-1000} passes: $long KiB; ratio $(awk "BEGIN { printf \"%.3f\", $long / $short }")"
