#!/bin/bash
# Two pixood builds side by side on the same machine: `pixood bench` interleaved (old, new) per model and round,
# printing end-to-end p50 / mean, whole-frame p50 (ms) and peak RSS (MB) per run. Used for the before/after
# table of the engine refactor in docs/BENCHMARKS.md.
#   benchmarks/scripts/compare_builds.sh OLD_PIXOOD NEW_PIXOOD [ROUNDS] [WORKDIR]
set -u
old=${1:?usage: benchmarks/scripts/compare_builds.sh OLD_PIXOOD NEW_PIXOOD [ROUNDS] [WORKDIR]}
new=${2:?usage: benchmarks/scripts/compare_builds.sh OLD_PIXOOD NEW_PIXOOD [ROUNDS] [WORKDIR]}
rounds=${3:-3}
work=${4:-compare-builds}
mkdir -p "$work"
for arch in dinov2_vits14 dinov3_vits16; do
  [ -f "$work/$arch.pixood" ] || "$old" random-model --arch "$arch" --classes 19 --prototypes 1000 --size 640 \
    --out "$work/$arch.pixood" > /dev/null
done
for round in $(seq "$rounds"); do
  for arch in dinov2_vits14 dinov3_vits16; do
    for which in old new; do
      bin=$old; [ "$which" = new ] && bin=$new
      json="$work/r${round}_${arch}_${which}.json"
      if ! "$bin" bench --model "$work/$arch.pixood" --size 640 --precision fp32 --iters 6 --warmup 2 --threads 2 \
          --energy none --json "$json" > /dev/null 2>&1; then
        echo "$round $arch $which FAILED"; continue
      fi
      python3 -c "import json,sys; j=json.load(open(sys.argv[1])); e=j['end_to_end']; w=j['end_to_end_whole_frame']; \
print(sys.argv[2], round(e['p50_ms'], 1), round(e['mean_ms'], 1), round(w['p50_ms'], 1), round(j['memory']['peak_rss_mb'], 1))" \
        "$json" "$round $arch $which"
    done
  done
done
