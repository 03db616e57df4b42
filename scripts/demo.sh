#!/usr/bin/env bash
# ./run demo: PixOOD end to end on built-in defaults. Makes the synthetic city world, fits a model on it with a
# small ViT whose weights pixood generates deterministically (no pretrained weights can be shipped: this shows the
# pipeline, not DINOv2's accuracy), detects on the world's LostAndFound-layout anomaly split, and evaluates the
# maps. Every step reuses its result from an earlier run (delete demo-out/ to start over).
set -euo pipefail
build=${1:?usage: demo.sh BUILD_DIR}
root=$(cd "$(dirname "$0")/.." && pwd)
out=${PIXOOD_DEMO_OUT:-$root/demo-out}
pixood="$build/pixood"
mkdir -p "$out"
start=$SECONDS
step() { echo; echo "== $1"; }

step "1. synthetic world (pixood synth)"
if [ ! -f "$out/world/synth.json" ]; then
  "$pixood" synth --out "$out/world" --kind city --frames 60 --val-frames 12 --anomalies --anomaly-frames 20 --seed 7
else
  echo "reusing $out/world"
fi

step "2. demo backbone: DINOv2-style ViT, D=192, 4 blocks, patch 14, deterministic random weights"
if [ ! -f "$out/demo_backbone.safetensors" ]; then
  "$pixood" random-backbone --arch dinov2_vits14 --embed-dim 192 --heads 3 --depth 4 --mlp 768 --layer-scale 0.1 \
    --pos-scale 0.1 --seed 1 --out "$out/demo_backbone.safetensors"
else
  echo "reusing $out/demo_backbone.safetensors"
fi

step "3. fit (pixood fit: features, decoder, prototypes, Neyman-Pearson model)"
if [ ! -f "$out/demo.pixood" ]; then
  "$pixood" fit --backbone "$out/demo_backbone.safetensors" --dataset cityscapes --root "$out/world" \
    --val-split val --size 448 --epochs 15 --lr 1e-3 --prototypes 100 --knn-epochs 20 --drop-empty-classes \
    --seed 42 --out "$out/demo.pixood"
else
  echo "reusing $out/demo.pixood (report: $out/demo.report.md)"
fi

step "4. detect on the anomaly split (pixood detect)"
"$pixood" detect --model "$out/demo.pixood" --input "$out/world/anomalies/leftImg8bit/test" --out "$out/detect" \
  --save-classes

step "5. evaluate the maps (pixood eval, LostAndFound protocols)"
"$pixood" eval --dataset laf --root "$out/world/anomalies" --protocol road,full --scores "$out/detect" \
  --name demo --worst 4 --out "$out/eval"

echo
echo "demo finished in $((SECONDS - start)) s"
echo "  overlays:    $out/detect/*.overlay.png (anomalous pixels in red), class maps *.classes.png"
echo "  evaluation:  $out/eval/report.md (PR/ROC curves pr_*.png, roc_*.png; worst frames under overlays/)"
echo "  fit report:  $out/demo.report.md"
