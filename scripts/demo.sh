#!/usr/bin/env bash
# ./run demo: the pipeline on built-in defaults. Until the synthetic world and `pixood fit` land, it runs a random
# ViT-S/14 PixOOD model (deterministic weights: it shows the pipeline and its speed, it detects nothing) on a
# generated 2048x1024 frame.
set -euo pipefail
build=${1:?usage: demo.sh BUILD_DIR}
root=$(cd "$(dirname "$0")/.." && pwd)
out=${PIXOOD_DEMO_OUT:-$root/demo-out}
mkdir -p "$out"
pixood="$build/pixood"
if [ ! -f "$out/random_vits14.pixood" ]; then
  "$pixood" random-model --arch dinov2_vits14 --classes 19 --prototypes 1000 --size 640 --out "$out/random_vits14.pixood"
fi
python3 - "$out/frame.png" <<'PY'
import struct, sys, zlib
w, h = 2048, 1024
rows = bytearray()
for y in range(h):
    rows.append(0)
    for x in range(w):
        rows += bytes(((x * 7 + y * 3) % 256, (x * y // 64) % 256, (255 - x // 8) % 256))
def chunk(tag, data):
    return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)
with open(sys.argv[1], "wb") as f:
    f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(bytes(rows), 6)) + chunk(b"IEND", b""))
PY
"$pixood" detect --model "$out/random_vits14.pixood" --input "$out/frame.png" --output "$out/detect" --save-heatmap
echo "demo: anomaly map, overlay and heatmap in $out/detect/"
