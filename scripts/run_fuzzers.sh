#!/usr/bin/env bash
# Runs every libFuzzer target in BUILD_DIR/tests/fuzz for FUZZ_SECONDS each, seeded from tests/fuzz/corpus/<name>/.
# The committed corpus is copied, never modified. Exits non-zero on the first crash, leak or sanitizer report.
set -euo pipefail
build=${1:?usage: run_fuzzers.sh BUILD_DIR}
build=$(cd "$build" && pwd)  # each target runs from its own work folder, so a relative path would not resolve
root=$(cd "$(dirname "$0")/.." && pwd)
seconds=${FUZZ_SECONDS:-10}
shopt -s nullglob
targets=("$build"/tests/fuzz/fuzz_*)
if [ ${#targets[@]} -eq 0 ]; then
  echo "[fuzz] no fuzz targets in $build/tests/fuzz" >&2
  exit 1
fi
for t in "${targets[@]}"; do
  [ -x "$t" ] || continue
  name=$(basename "$t")
  work=$(mktemp -d)
  if [ -d "$root/tests/fuzz/corpus/$name" ]; then cp -r "$root/tests/fuzz/corpus/$name/." "$work/"; fi
  echo "[fuzz] $name for ${seconds}s"
  if ! (cd "$work" && "$t" -max_total_time="$seconds" -rss_limit_mb=2048 -timeout=10 -print_final_stats=0 . \
        > "$work/log" 2>&1); then
    tail -n 60 "$work/log" >&2
    echo "[fuzz] $name FAILED (crash inputs and log in $work)" >&2
    exit 1
  fi
  rm -rf "$work"
done
echo "[fuzz] all targets ran clean"
