#!/usr/bin/env bash
# Every figure of docs/BENCHMARKS.md, in the order it lists them, logged to OUT/<step>.log. Run on an idle
# machine after `./run build`, with the reference Python environment (scripts/requirements-reference.txt):
#   benchmarks/scripts/measure_all.sh [OUT] [PYTHON]
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
out=${1:-$root/bench-out}
py=${2:-python3}
b=$root/build
mkdir -p "$out"
cd "$root"
log() { echo "[measure] $1 -> $out/$1.log"; }
run() { local name=$1; shift; log "$name"; { echo "\$ $*"; date -u; uptime; "$@"; } >"$out/$name.log" 2>&1; }

run machine lscpu
run peak "$b/benchmarks/bench_peak"
run kernels "$b/benchmarks/bench_kernels" --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
run prototypes_peers "$py" benchmarks/scripts/peers/prototypes_peers.py --bench "$b/benchmarks/bench_kernels" --threads 2 --rounds 5
run scoring_pixood "$b/benchmarks/bench_scoring" --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
run scoring_scipy "$py" benchmarks/scripts/peers/scoring_scipy.py --patches 990 48510
run metrics "$b/benchmarks/bench_metrics" --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
run pipeline_peers "$py" benchmarks/scripts/peers/pipeline_peers.py --pixood "$b/pixood" --threads 2 --iters 21 --rounds 3 \
  --pixood-baseline --out "$out/pipeline"
run export_peers "$root/.venv/bin/python" benchmarks/scripts/peers/export_peers.py --pixood "$b/pixood" --threads 2 --iters 21 \
  --rounds 3 --out "$out/export"
run backbone_peers "$py" benchmarks/scripts/peers/backbone_peers.py --pixood "$b/pixood" --threads 2 --iters 20 --out "$out/backbone"
echo "[measure] done: $out"
