#!/usr/bin/env bash
# A fuzz campaign: each libFuzzer target in BUILD_DIR/tests/fuzz runs for its share of HOURS (one job at a time),
# from the committed corpus merged with the campaign's own (kept in BUILD_DIR/campaign/<target>/ across runs),
# optionally stopping at FUZZ_RUNS executions. Afterwards each corpus is minimised (-merge=1) back into
# tests/fuzz/corpus/<target>/, and BUILD_DIR/campaign/summary.md records executions, coverage and findings
# (crash / leak / timeout inputs stay in BUILD_DIR/campaign/<target>/findings/). Exits non-zero on any finding.
set -euo pipefail
build=${1:?usage: fuzz_campaign.sh BUILD_DIR HOURS [TARGET...]}
hours=${2:?usage: fuzz_campaign.sh BUILD_DIR HOURS [TARGET...]}
shift 2
build=$(cd "$build" && pwd)
root=$(cd "$(dirname "$0")/.." && pwd)
shopt -s nullglob
if [ $# -gt 0 ]; then
  targets=(); for n in "$@"; do targets+=("$build/tests/fuzz/$n"); done
else
  targets=("$build"/tests/fuzz/fuzz_*)
fi
[ ${#targets[@]} -gt 0 ] || { echo "[campaign] no fuzz targets in $build/tests/fuzz" >&2; exit 1; }
seconds=$(awk -v h="$hours" -v n="${#targets[@]}" 'BEGIN { s = int(h * 3600 / n); print (s < 1 ? 1 : s) }')
runs=${FUZZ_RUNS:--1}
camp="$build/campaign"
mkdir -p "$camp"
summary="$camp/summary.md"
{
  echo "# Fuzz campaign $(date -u +%Y-%m-%dT%H:%MZ)"
  echo
  echo "$(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg); ${seconds} s per target, runs cap ${runs}; $(clang --version | head -1)"
  echo
  echo "| target | executions | exec/s | coverage (cov) | features (ft) | corpus files (minimised) | findings |"
  echo "|---|---|---|---|---|---|---|"
} > "$summary"
found=0
for t in "${targets[@]}"; do
  name=$(basename "$t")
  dir="$camp/$name"
  mkdir -p "$dir/corpus" "$dir/findings"
  [ -d "$root/tests/fuzz/corpus/$name" ] && cp -rn "$root/tests/fuzz/corpus/$name/." "$dir/corpus/" 2>/dev/null || true
  echo "[campaign] $name: ${seconds} s (runs cap $runs)"
  set +e
  (cd "$dir" && "$t" -max_total_time="$seconds" -runs="$runs" -rss_limit_mb=2048 -timeout=20 -print_final_stats=1 \
     -close_fd_mask=1 -artifact_prefix="$dir/findings/" corpus > "$dir/log" 2>&1)
  rc=$?
  set -e
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$dir/log" | tail -1 | awk '{print $2}')
  rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$dir/log" | tail -1 | awk '{print $2}')
  cov=$(grep -o 'cov: [0-9]*' "$dir/log" | tail -1 | awk '{print $2}')
  ft=$(grep -o 'ft: [0-9]*' "$dir/log" | tail -1 | awk '{print $2}')
  findings=$(ls "$dir/findings" | wc -l)
  # Minimise: the files that keep the edge coverage (hit counts ignored, so the committed corpus stays small),
  # written back to the committed corpus; the campaign's full corpus stays in $dir/corpus for the next run.
  min="$dir/min"
  rm -rf "$min"; mkdir -p "$min"
  (cd "$dir" && "$t" -merge=1 -use_counters=0 -rss_limit_mb=2048 -timeout=20 -close_fd_mask=1 "$min" corpus > "$dir/merge.log" 2>&1) || true
  if [ "$(ls "$min" | wc -l)" -gt 0 ]; then
    rm -rf "$root/tests/fuzz/corpus/$name"
    mkdir -p "$root/tests/fuzz/corpus/$name"
    cp "$min"/* "$root/tests/fuzz/corpus/$name/"
  fi
  nmin=$(ls "$root/tests/fuzz/corpus/$name" 2>/dev/null | wc -l)
  status=$([ "$rc" -eq 0 ] && [ "$findings" -eq 0 ] && echo none || echo "**$findings (exit $rc), see $dir/findings**")
  echo "| $name | ${execs:-?} | ${rate:-?} | ${cov:-?} | ${ft:-?} | $nmin | $status |" >> "$summary"
  if [ "$rc" -ne 0 ] || [ "$findings" -ne 0 ]; then found=1; tail -n 40 "$dir/log" >&2; fi
done
cat "$summary"
exit $found
