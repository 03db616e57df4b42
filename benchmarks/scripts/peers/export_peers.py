"""ONNX Runtime (CPU EP) running pixood's own ONNX export vs `pixood bench`, same machine, model, frame, threads.

The honest "same graph, other runtime" comparison: the graphs are `pixood export`'s, so both systems compute the
same function on the same preprocessed input (checked here against the export's reference outputs).

    .venv/bin/python benchmarks/scripts/peers/export_peers.py --pixood build/pixood [--model M.pixood] [--threads 2]
        [--iters 20] [--rounds 3] [--warmup 2] [--label 640] [--arch dinov2_vits14] [--depth 0] [--classes 19]
        [--prototypes 1000] [--scoring lut] [--out DIR]

Without --model, `pixood random-model` writes a random --arch (default DINOv2 ViT-S/14, --depth 0 = all its
blocks) with --classes x --prototypes (default 19 x 1000, the paper's head size). The frame is a generated 2048x1024 street-like PNG. Needs the project venv (numpy, onnxruntime).
Timing is round robin: each round runs ORT's head graph, ORT's scoring graph and one `pixood bench` process
(--iters / --rounds each); medians over all rounds (pixood: the median of its rounds' p50).
"""
import argparse
import datetime
import json
import os
import platform
import statistics
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "..", "python"))
from peer_common import timings_ms, write_png_rgb8  # noqa: E402


def frame_rows(w, h):
    """A street-like RGB frame (sky, facades, road, a bright object), as PNG scanlines with filter bytes."""
    yy, xx = np.mgrid[0:h, 0:w]
    img = np.zeros((h, w, 3), np.float32)
    v = yy / h
    img[v < 0.35] = (120, 170, 230)
    img[(v >= 0.35) & (v < 0.6)] = (150, 90, 70)
    img[v >= 0.6] = (105, 105, 110)
    img += 20 * np.sin(xx[..., None] * np.array([0.031, 0.047, 0.023]))[..., :3]
    img[(np.abs(xx - w * 0.6) < w * 0.03) & (np.abs(yy - h * 0.8) < h * 0.04)] = (250, 240, 40)
    img = np.clip(img, 0, 255).astype(np.uint8)
    return b"".join(b"\x00" + img[y].tobytes() for y in range(h))


def run(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"failed: {' '.join(cmd)}\n{r.stdout}\n{r.stderr}")
    return r.stdout


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pixood", default="build/pixood")
    ap.add_argument("--model")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--iters", type=int, default=20)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--warmup", type=int, default=2)
    ap.add_argument("--label", type=int, default=640)
    ap.add_argument("--arch", default="dinov2_vits14")
    ap.add_argument("--depth", type=int, default=0)
    ap.add_argument("--classes", type=int, default=19)
    ap.add_argument("--prototypes", type=int, default=1000)
    ap.add_argument("--scoring", default="lut", choices=["lut", "exact"])
    ap.add_argument("--out", default="out/export_peers")
    a = ap.parse_args()
    import onnxruntime as ort

    os.makedirs(a.out, exist_ok=True)
    model = a.model
    if not model:
        model = os.path.join(a.out, f"{a.arch}_d{a.depth}_{a.classes}x{a.prototypes}.pixood")
        if not os.path.exists(model):
            run([a.pixood, "random-model", "--arch", a.arch, "--depth", str(a.depth), "--classes", str(a.classes),
                 "--prototypes", str(a.prototypes), "--size", str(a.label), "--out", model])
    W, H = 2048, 1024
    frame = os.path.join(a.out, "frame.png")
    write_png_rgb8(frame, W, H, frame_rows(W, H))
    exp = os.path.join(a.out, "export")
    t0 = time.perf_counter()
    run([a.pixood, "export", "--model", model, "--input-size", f"{W}x{H}", "--label", str(a.label), "--scoring",
         a.scoring, "--reference-image", frame, "--out", exp])
    export_s = time.perf_counter() - t0
    man = json.load(open(os.path.join(exp, "pixood-export.json")))
    ref = {k: np.load(os.path.join(exp, "reference", f"{k}.npy")) for k in ("input", "logits", "distances", "anomaly")}

    so = ort.SessionOptions()
    so.intra_op_num_threads = a.threads
    so.inter_op_num_threads = 1
    head = ort.InferenceSession(os.path.join(exp, "pixood_head.onnx"), so, providers=["CPUExecutionProvider"])
    scoring = ort.InferenceSession(os.path.join(exp, "pixood_scoring.onnx"), so, providers=["CPUExecutionProvider"])
    logits, distances = head.run(["logits", "distances"], {"image": ref["input"]})
    (anomaly,) = scoring.run(["anomaly"], {"logits": logits, "distances": distances})
    dev = {"logits": float(np.abs(logits - ref["logits"]).max() / np.abs(ref["logits"]).max()),
           "distances": float(np.abs(distances - ref["distances"]).max() / np.abs(ref["distances"]).max()),
           "anomaly": float(np.abs(anomaly - ref["anomaly"]).max())}

    per_round = max(1, a.iters // a.rounds)
    ort_head, ort_scoring, px = [], [], []
    bench_json = os.path.join(a.out, "pixood_bench.json")
    for _ in range(a.rounds):
        ort_head += timings_ms(lambda: head.run(None, {"image": ref["input"]}), a.warmup, per_round)
        ort_scoring += timings_ms(lambda: scoring.run(None, {"logits": logits, "distances": distances}), a.warmup,
                                  per_round)
        run([a.pixood, "bench", "--model", model, "--image", frame, "--size", str(a.label), "--scoring", a.scoring,
             "--iters", str(per_round), "--warmup", str(a.warmup), "--threads", str(a.threads), "--energy", "none",
             "--json", bench_json])
        px.append(json.load(open(bench_json)))

    def p50(stage):
        return statistics.median(r["stages"][stage]["p50_ms"] for r in px)

    px_head = statistics.median(sum(r["stages"][s]["p50_ms"] for s in ("backbone", "decoder", "prototypes"))
                                for r in px)
    px_scoring = statistics.median(r["stages"]["scoring"]["p50_ms"] + r["stages"]["upsample"]["p50_ms"] for r in px)
    oh, osc = statistics.median(ort_head), statistics.median(ort_scoring)
    cpu = platform.processor() or "?"
    try:
        cpu = [l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")][0]
    except (OSError, IndexError):
        pass
    load = os.getloadavg()[0]
    inp = man["preprocess"]
    lines = [
        f"export_peers: {datetime.date.today()}, {cpu}, {os.cpu_count()} cores, {a.threads} threads, "
        f"1-min load {load:.1f} at the end; onnxruntime {ort.__version__}, numpy {np.__version__}",
        f"model: {os.path.basename(model)} ({man['backbone']['arch']}, {len(man['classes'])} classes), frame "
        f"{W}x{H} -> network input {inp['input_width']}x{inp['input_height']}, scoring {a.scoring}, fp32; "
        f"export took {export_s:.1f} s; {a.rounds} rounds x {per_round} iterations",
        "",
        "| part | ONNX Runtime (pixood's graph) | pixood | pixood / ORT |",
        "|---|---:|---:|---:|",
        f"| backbone + decoder + prototype distances | {oh:.1f} ms | {px_head:.1f} ms | {px_head / oh:.2f} |",
        f"| N-P scoring + upsample + 1 - max | {osc:.2f} ms | {px_scoring:.2f} ms | {px_scoring / osc:.2f} |",
        f"| both graphs (no preprocessing) | {oh + osc:.1f} ms | {px_head + px_scoring:.1f} ms | "
        f"{(px_head + px_scoring) / (oh + osc):.2f} |",
        "",
        f"pixood stages (p50): backbone {p50('backbone'):.1f}, decoder {p50('decoder'):.1f}, prototypes "
        f"{p50('prototypes'):.1f}, scoring {p50('scoring'):.2f}, upsample {p50('upsample'):.2f} ms",
        f"ORT vs pixood's reference outputs: logits {dev['logits']:.1e} x max, distances {dev['distances']:.1e} x max, "
        f"anomaly {dev['anomaly']:.1e}",
    ]
    text = "\n".join(lines)
    print(text)
    open(os.path.join(a.out, "export_peers.md"), "w").write(text + "\n")
    json.dump({"ort_head_ms": ort_head, "ort_scoring_ms": ort_scoring, "pixood": px, "deviation": dev},
              open(os.path.join(a.out, "export_peers.json"), "w"))


if __name__ == "__main__":
    main()
