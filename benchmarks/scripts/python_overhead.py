#!/usr/bin/env python3
"""Python `Session.detect` overhead against the C++ call, at label 640 (docs/BENCHMARKS.md, "Python module").

One process: a random-weight ViT-S/14 model (`pixood random-model`, 19 classes x 1000 prototypes), a 2048x1024
uint8 RGB frame. Per call, the wall time of `s.detect(img)` in Python against `r.times["total_ms"]`, the C++
Session's own measure of the same call (preprocess ... upsample); the difference is what the binding adds
(argument checks, the view, the result object, GIL release and reacquire). Then `pixood bench` on the same model
and frame size for the CLI's figure. Medians over --iters calls, after --warmup.

usage: PYTHONPATH=build/python .venv/bin/python benchmarks/scripts/python_overhead.py --pixood build/pixood [--iters 15]
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pixood", default="build/pixood")
    ap.add_argument("--size", type=int, default=640)
    ap.add_argument("--iters", type=int, default=15)
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--precision", default="fp32")
    ap.add_argument("--arch", default="dinov2_vits14", help="random-model --arch (a small one for a quick check)")
    ap.add_argument("--model-args", default="", help="more random-model options, e.g. '--depth 2 --embed-dim 64'")
    args = ap.parse_args()
    import pixood
    with tempfile.TemporaryDirectory() as tmp:
        model = os.path.join(tmp, "vits14.pixood")
        subprocess.run([args.pixood, "random-model", "--arch", args.arch, *args.model_args.split(), "--size",
                        str(args.size), "--out", model], check=True, capture_output=True)
        s = pixood.Model(model).session(threads=args.threads, precision=args.precision)
        img = np.random.default_rng(0).integers(0, 256, (1024, 2048, 3), dtype=np.uint8)
        for _ in range(args.warmup):
            s.detect(img)
        wall, inner = [], []
        for _ in range(args.iters):
            t = time.perf_counter()
            r = s.detect(img)
            wall.append(1e3 * (time.perf_counter() - t))
            inner.append(r.times["total_ms"])
        over = [w - c for w, c in zip(wall, inner)]
        med_over, med_inner = statistics.median(over), statistics.median(inner)
        print(f"label {args.size}, {args.precision}, {args.threads} threads, {args.iters} calls, load "
              f"{os.getloadavg()[0]:.1f}")
        print(f"  Python s.detect wall  median {statistics.median(wall):8.2f} ms")
        print(f"  C++ Session total_ms  median {med_inner:8.2f} ms")
        print(f"  overhead (wall - C++) median {med_over:8.3f} ms = {100 * med_over / med_inner:.3f} % "
              f"(max {max(over):.3f} ms)")
        bench_json = os.path.join(tmp, "bench.json")
        png = os.path.join(tmp, "frame.png")
        sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tests", "python"))
        from pngio import write_png
        write_png(png, img)
        subprocess.run([args.pixood, "bench", "--model", model, "--image", png, "--size", str(args.size), "--iters",
                        str(args.iters), "--warmup", str(args.warmup), "--threads", str(args.threads),
                        "--precision", args.precision, "--json", bench_json], check=True, capture_output=True)
        e = json.load(open(bench_json))["end_to_end"]
        print(f"  pixood bench (CLI, same model and size, inference without preprocess) p50 {e['p50_ms']:8.2f} ms")


if __name__ == "__main__":
    main()
