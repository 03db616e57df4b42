#!/usr/bin/env bash
# A fuzz campaign: each libFuzzer target in BUILD_DIR/tests/fuzz runs for its share of HOURS (FUZZ_JOBS targets at
# a time, default 1; FUZZ_WORKERS processes per target sharing its corpus, default 1: jobs × workers = cores is the
# most that helps), from the committed corpus merged with the campaign's own (kept in BUILD_DIR/campaign/<target>/
# across runs), optionally stopping at FUZZ_RUNS executions. Afterwards each corpus is minimised (-merge=1) back into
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
jobs=${FUZZ_JOBS:-1}
[[ "$jobs" =~ ^[1-9][0-9]*$ ]] || { echo "[campaign] FUZZ_JOBS must be a positive integer, got '$jobs'" >&2; exit 2; }
# Each target's share of the wall time: with J at a time, ceil(n / J) rounds of HOURS / rounds each.
seconds=$(awk -v h="$hours" -v n="${#targets[@]}" -v j="$jobs" \
  'BEGIN { r = int((n + j - 1) / j); s = int(h * 3600 / r); print (s < 1 ? 1 : s) }')
runs=${FUZZ_RUNS:--1}
workers=${FUZZ_WORKERS:-1}
[[ "$workers" =~ ^[1-9][0-9]*$ ]] || { echo "[campaign] FUZZ_WORKERS must be a positive integer, got '$workers'" >&2; exit 2; }
# FUZZ_RUNS caps a target's executions in all: each worker runs its share.
worker_runs=$([ "$runs" -lt 0 ] && echo -1 || echo $(((runs + workers - 1) / workers)))
# Without the allocation stacks ASan records for every malloc the targets run 1.0-2.4x faster; a finding is
# still caught and its input saved, and rerunning that input (BUILD_DIR/tests/fuzz/TARGET INPUT) gives the stacks.
export ASAN_OPTIONS=${ASAN_OPTIONS:-malloc_context_size=0}
camp="$build/campaign"
mkdir -p "$camp"
summary="$camp/summary.md"
{
  echo "# Fuzz campaign $(date -u +%Y-%m-%dT%H:%MZ)"
  echo
  echo "$(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg); ${seconds} s per target, runs cap ${runs}, ${jobs} at a time, ${workers} worker(s) each;" \
    "ASAN_OPTIONS=$ASAN_OPTIONS; $(clang --version | head -1)"
  echo
  echo "| target | executions | exec/s | coverage (cov) | features (ft) | corpus files (minimised) | findings |"
  echo "|---|---|---|---|---|---|---|"
} > "$summary"
# One target: fuzz, minimise, and write its summary row to $dir/row; returns non-zero on a finding.
campaign_target() {
  local t=$1 name dir rc execs rate cov ft findings min nmin status w p
  local -a pids=()
  name=$(basename "$t")
  dir="$camp/$name"
  mkdir -p "$dir/corpus" "$dir/findings"
  [ -d "$root/tests/fuzz/corpus/$name" ] && cp -rn "$root/tests/fuzz/corpus/$name/." "$dir/corpus/" 2>/dev/null || true
  echo "[campaign] $name: ${seconds} s (runs cap $runs)"
  rm -f "$dir"/log.*
  # Workers share the corpus folder; each reloads the units the others add (-reload=1).
  for ((w = 1; w <= workers; w++)); do
    (cd "$dir" && exec "$t" -max_total_time="$seconds" -runs="$worker_runs" -rss_limit_mb=2048 -timeout=20 \
       -print_final_stats=1 -reload=1 -close_fd_mask=1 -artifact_prefix="$dir/findings/" corpus > "$dir/log.$w" 2>&1) &
    pids+=($!)
  done
  rc=0
  for p in "${pids[@]}"; do wait "$p" || rc=$?; done
  # Executions and exec/s add up over the workers; coverage and features are each worker's, the largest shown.
  execs=$(cat "$dir"/log.* | awk '/stat::number_of_executed_units:/ { s += $2; n++ } END { if (n) print s }')
  rate=$(cat "$dir"/log.* | awk '/stat::average_exec_per_sec:/ { s += $2; n++ } END { if (n) print s }')
  cov=$(cat "$dir"/log.* | grep -o 'cov: [0-9]*' | awk '$2 > m { m = $2 } END { if (m) print m }' || true)
  ft=$(cat "$dir"/log.* | grep -o 'ft: [0-9]*' | awk '$2 > m { m = $2 } END { if (m) print m }' || true)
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
  echo "| $name | ${execs:-?} | ${rate:-?} | ${cov:-?} | ${ft:-?} | $nmin | $status |" > "$dir/row"
  echo "[campaign] $name: done, ${execs:-?} executions"
  if [ "$rc" -ne 0 ] || [ "$findings" -ne 0 ]; then tail -n 40 "$dir"/log.* >&2; return 1; fi
  return 0
}

found=0
running=0
for t in "${targets[@]}"; do
  rm -f "$camp/$(basename "$t")/row"
  if [ "$running" -ge "$jobs" ]; then wait -n || found=1; running=$((running - 1)); fi
  campaign_target "$t" &
  running=$((running + 1))
done
while [ "$running" -gt 0 ]; do wait -n || found=1; running=$((running - 1)); done
for t in "${targets[@]}"; do
  row="$camp/$(basename "$t")/row"
  if [ -f "$row" ]; then cat "$row" >> "$summary"; else echo "| $(basename "$t") | ? | | | | | **no result** |" >> "$summary"; found=1; fi
done
cat "$summary"
exit $found
