#!/usr/bin/env python3
"""Backbone speed, side by side on this machine: pixood vs ONNX Runtime (CPU EP), OpenVINO (CPU plugin, f32 and
bf16 hints, on the same ONNX file), PyTorch and optionally the ggml-based dinov2.cpp, same weights.

Builds ViT-S models with random weights in transformers (Dinov2Model for DINOv2-S/14 at 630x308, DINOv3ViTModel
for DINOv3-S/16 at 640x320), saves them as model.safetensors (what pixood loads), exports the same modules to
ONNX, and times each system's forward pass with the same thread count, round robin: --iters runs are split into
--rounds, and in each round every system runs its share in turn (medians over all rounds). pixood is timed by its
own CLI (`pixood features --repeat N`, forward only; the median of its rounds' medians) on the same input size.

Needs (PyPI): torch, transformers, safetensors, onnx, onnxruntime, openvino, numpy (and gguf for --dinov2-cpp).
Usage: python benchmarks/scripts/peers/backbone_peers.py --pixood build/pixood [--threads 2] [--iters 20] [--rounds 4]
           [--torch] [--no-openvino] [--dinov2-cpp CHECKOUT] [--out DIR]
"""
import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile

import numpy as np

from peer_common import write_png_rgb8


def write_png(path, width, height):
    """A deterministic RGB test image (stdlib only)."""
    rows = bytearray()
    for y in range(height):
        rows.append(0)
        for x in range(width):
            rows += bytes(((x * 7 + y * 3) % 256, (x * y) % 256, (255 - x // 8) % 256))
    write_png_rgb8(path, width, height, rows)


def build_model(family):
    import torch
    from transformers import Dinov2Config, Dinov2Model, DINOv3ViTConfig, DINOv3ViTModel
    torch.manual_seed(0)
    if family == "dinov2":
        cfg = Dinov2Config(hidden_size=384, num_hidden_layers=12, num_attention_heads=6, intermediate_size=1536,
                           image_size=518, patch_size=14, layer_norm_eps=1e-6)
        return Dinov2Model(cfg).eval(), (308, 630)
    cfg = DINOv3ViTConfig(hidden_size=384, num_hidden_layers=12, num_attention_heads=6, intermediate_size=1536,
                          patch_size=16, num_register_tokens=4, layer_norm_eps=1e-5, rope_theta=100.0)
    return DINOv3ViTModel(cfg).eval(), (320, 640)


def run_pixood(pixood, model_dir, image, label, threads, iters, precision="fp32", env_extra=None):
    out = os.path.join(model_dir, f"features_{precision}.npy")
    cmd = [pixood, "features", "--backbone", os.path.join(model_dir, "model.safetensors"), "--image", image,
           "--size", str(label), "--taps", "2,5,8,11", "--out", out, "--repeat", str(iters), "--threads", str(threads),
           "--precision", precision]
    res = subprocess.run(cmd, capture_output=True, text=True,
                         env=dict(os.environ, OMP_NUM_THREADS=str(threads), **(env_extra or {})))
    if res.returncode != 0:
        sys.exit(f"pixood failed: {res.stdout}{res.stderr}")
    lines = res.stdout.splitlines()
    ms = float([l for l in lines if l.startswith("backbone_ms:")][0].split()[1])
    rss_mb = float([l for l in lines if l.startswith("peak_rss_mb:")][0].split()[1])
    return ms, rss_mb, out


def dinov2_cpp(checkout, model, model_dir, width, height, patch, threads, converter_path):
    """The ggml-based dinov2.cpp (a checkout built by the user in CHECKOUT/build; nothing here builds it): converts
    the same weights with its own scripts/dinov2-to-gguf.py (f16 weights, its only choice; the script reads only
    image-classification checkpoints from a folder whose name holds "imagenet", so the backbone is saved inside a
    Dinov2ForImageClassification; `converter_path` is put first on its PYTHONPATH, e.g. a transformers 4.x it was
    written for) and returns a timer that runs its `inference` binary and parses its own "graph computation took N
    ms" (graph build + allocation + compute of one forward pass, in a fresh process). It resizes its input to the
    next multiple of the patch above, so it gets a frame one patch smaller: the same 45x22 grid."""
    from transformers import Dinov2ForImageClassification
    binary = os.path.join(checkout, "build", "bin", "inference")
    if not os.access(binary, os.X_OK):
        sys.exit(f"dinov2.cpp: no {binary}: build the checkout first (its README)")
    clf_dir = os.path.join(model_dir, "ggml-imagenet")
    clf = Dinov2ForImageClassification(model.config)
    clf.dinov2.load_state_dict(model.state_dict())
    clf.save_pretrained(clf_dir, safe_serialization=True)
    image = os.path.join(model_dir, "frame_ggml.png")
    write_png(image, width - patch, height - patch)
    gguf = os.path.join(model_dir, "ggml-model.gguf")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (converter_path, os.path.join(checkout, "src")) if p))
    res = subprocess.run([sys.executable, os.path.join(checkout, "scripts", "dinov2-to-gguf.py"), "--model_name",
                          clf_dir], capture_output=True, text=True, cwd=model_dir, env=env)
    if res.returncode != 0 or not os.path.exists(gguf):
        sys.exit(f"dinov2.cpp conversion failed: {res.stdout[-2000:]}{res.stderr[-2000:]}")

    def run_once():
        r = subprocess.run([binary, "-t", str(threads), "-m", gguf, "-i", image], capture_output=True, text=True,
                           cwd=model_dir,
                           env=dict(os.environ, OMP_NUM_THREADS=str(threads)))
        line = [l for l in (r.stdout + r.stderr).splitlines() if "graph computation took" in l]
        if r.returncode != 0 or not line:
            sys.exit(f"dinov2.cpp failed: {r.stdout[-2000:]}{r.stderr[-2000:]}")
        return float(line[0].split("took")[1].split()[0])

    return run_once


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pixood", required=True)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--iters", type=int, default=20, help="timed runs of each system, split over --rounds")
    ap.add_argument("--rounds", type=int, default=4, help="rounds in which every system takes its turn")
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--families", default="dinov2,dinov3")
    ap.add_argument("--torch", action="store_true", help="also time PyTorch fp32 and bf16 autocast")
    ap.add_argument("--no-openvino", action="store_true", help="skip OpenVINO (f32 and bf16 hints)")
    ap.add_argument("--pixood-passive", action="store_true",
                    help="also time pixood with OMP_WAIT_POLICY=PASSIVE (threads sleep at barriers instead of "
                         "spinning: much faster when other processes share the cores)")
    ap.add_argument("--dinov2-cpp", metavar="CHECKOUT", default=None,
                    help="also time the ggml-based dinov2.cpp built in CHECKOUT/build (DINOv2 only)")
    ap.add_argument("--dinov2-cpp-pythonpath", default="",
                    help="put first on the PYTHONPATH of dinov2.cpp's converter (a transformers 4.x it was written for)")
    ap.add_argument("--out", default=None, help="folder for models and the JSON result (default: a temp dir)")
    args = ap.parse_args()

    import torch
    import onnxruntime as ort
    from peer_common import OPENVINO_PRECISIONS, openvino_session, timings_ms
    torch.set_num_threads(args.threads)
    work = args.out or tempfile.mkdtemp(prefix="pixood-peers-")
    os.makedirs(work, exist_ok=True)
    per_round = max(1, -(-args.iters // args.rounds))
    results = {"machine": platform.processor() or platform.machine(), "threads": args.threads,
               "onnxruntime": ort.__version__, "torch": torch.__version__, "iters_per_round": per_round,
               "rounds": args.rounds, "rows": []}
    for family in args.families.split(","):
        model, (h, w) = build_model(family)
        mdir = os.path.join(work, family)
        model.save_pretrained(mdir, safe_serialization=True)
        image = os.path.join(mdir, "frame.png")
        write_png(image, w, h)  # already at the target size: pixood's resize is the identity, as here
        x = torch.randn(1, 3, h, w)
        onnx_path = os.path.join(mdir, "model.onnx")
        torch.onnx.export(model, (x,), onnx_path, input_names=["pixel_values"], output_names=["last_hidden_state"],
                          opset_version=17, dynamo=False)
        so = ort.SessionOptions()
        so.intra_op_num_threads = args.threads
        so.inter_op_num_threads = 1
        sess = ort.InferenceSession(onnx_path, so, providers=["CPUExecutionProvider"])
        xn = x.numpy()
        ref = sess.run(None, {"pixel_values": xn})[0]
        # Every peer as name -> fn() timed in-process; pixood and dinov2.cpp run as processes below.
        peers = {"onnxruntime_fp32": lambda: sess.run(None, {"pixel_values": xn})}
        row = {"model": family, "size": f"{w}x{h}"}
        if not args.no_openvino:
            for prec in OPENVINO_PRECISIONS:
                run, effective, version = openvino_session(onnx_path, prec, args.threads)
                results["openvino"] = version
                row[f"openvino_{prec}_effective_precision"] = effective
                row[f"openvino_{prec}_max_abs_err"] = float(np.abs(run({"pixel_values": xn})[0] - ref).max())
                peers[f"openvino_{prec}"] = lambda run=run: run({"pixel_values": xn})
        if args.torch:
            def torch_call(bf16):
                def call():
                    with torch.inference_mode(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
                        return model(x)
                return call
            peers["torch_fp32"], peers["torch_bf16"] = torch_call(False), torch_call(True)
        ggml = None
        if args.dinov2_cpp and family == "dinov2":
            ggml = dinov2_cpp(args.dinov2_cpp, model, mdir, w, h, 14, args.threads, args.dinov2_cpp_pythonpath)
        times = {k: [] for k in peers}
        variants = {"fp32": ("fp32", None), "bf16": ("bf16", None)}
        if args.pixood_passive:
            variants.update({f"{p}_passive": (p, {"OMP_WAIT_POLICY": "PASSIVE"}) for p in ("fp32", "bf16")})
        pixood_rounds = {k: [] for k in variants}
        ggml_times = []
        for rnd in range(args.rounds):
            for name, fn in peers.items():
                times[name] += timings_ms(fn, args.warmup if rnd == 0 else 1, per_round)
            for name, (prec, env_extra) in variants.items():
                ms, rss, out = run_pixood(args.pixood, mdir, image, w, args.threads, per_round, prec, env_extra)
                pixood_rounds[name].append(ms)
                row[f"pixood_{name}_peak_rss_mb"] = rss
                row[f"pixood_{name}_features"] = out
            if ggml:
                ggml_times += [ggml() for _ in range(per_round)]
            print(f"{family}: round {rnd + 1}/{args.rounds} done", flush=True)
        ort_ms = statistics.median(times["onnxruntime_fp32"])
        for name, ts in times.items():
            row[f"{name}_ms"] = statistics.median(ts)
            row[f"{name}_min_ms"] = min(ts)
        for name in variants:
            row[f"pixood_{name}_ms"] = statistics.median(pixood_rounds[name])
            row[f"ratio_{name}"] = row[f"pixood_{name}_ms"] / ort_ms
            for peer in ("openvino_f32", "openvino_bf16", "torch_fp32", "torch_bf16", "dinov2_cpp_f16"):
                if f"{peer}_ms" in row or (peer == "dinov2_cpp_f16" and ggml_times):
                    ref_ms = statistics.median(ggml_times) if peer == "dinov2_cpp_f16" else row[f"{peer}_ms"]
                    row[f"pixood_{name}_vs_{peer}"] = row[f"pixood_{name}_ms"] / ref_ms
        if ggml_times:
            row["dinov2_cpp_f16_ms"] = statistics.median(ggml_times)
            row["dinov2_cpp_f16_min_ms"] = min(ggml_times)
        f32, bf = np.load(row["pixood_fp32_features"]), np.load(row["pixood_bf16_features"])
        row["bf16_max_abs_err"] = float(np.abs(bf - f32).max())
        row["features_max_abs"] = float(np.abs(f32).max())
        results["rows"].append(row)
        print(json.dumps(row), flush=True)
    with open(os.path.join(work, "backbone_peers.json"), "w") as f:
        json.dump(results, f, indent=1)
    print(f"results: {os.path.join(work, 'backbone_peers.json')}")


if __name__ == "__main__":
    main()
