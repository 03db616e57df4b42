#!/usr/bin/env python3
"""Backbone speed, side by side on this machine: pixood vs ONNX Runtime (CPU EP) and PyTorch, same weights.

Builds ViT-S models with random weights in transformers (Dinov2Model for DINOv2-S/14 at 630x308, DINOv3ViTModel
for DINOv3-S/16 at 640x320), saves them as model.safetensors (what pixood loads), exports the same modules to
ONNX, and times each system's forward pass (median of --iters after --warmup) with the same thread count.
pixood is timed by its own CLI (`pixood features --repeat N`, forward only) on the same input size.

Needs (PyPI): torch, transformers, safetensors, onnx, onnxruntime, numpy.
Usage: python bench/peers/backbone_peers.py --pixood build/pixood [--threads 2] [--iters 20] [--out DIR]
"""
import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile

import numpy as np

from peer_common import median_ms, write_png_rgb8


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


def run_pixood(pixood, model_dir, image, label, threads, iters, precision="fp32"):
    out = os.path.join(model_dir, f"features_{precision}.npy")
    cmd = [pixood, "features", "--backbone", os.path.join(model_dir, "model.safetensors"), "--image", image,
           "--size", str(label), "--taps", "2,5,8,11", "--out", out, "--repeat", str(iters), "--threads", str(threads),
           "--precision", precision]
    res = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ, OMP_NUM_THREADS=str(threads)))
    if res.returncode != 0:
        sys.exit(f"pixood failed: {res.stdout}{res.stderr}")
    lines = res.stdout.splitlines()
    ms = float([l for l in lines if l.startswith("backbone_ms:")][0].split()[1])
    rss_mb = float([l for l in lines if l.startswith("peak_rss_mb:")][0].split()[1])
    return ms, rss_mb, out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pixood", required=True)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--iters", type=int, default=20)
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--families", default="dinov2,dinov3")
    ap.add_argument("--torch", action="store_true", help="also time PyTorch fp32 and bf16 autocast")
    ap.add_argument("--out", default=None, help="folder for models and the JSON result (default: a temp dir)")
    args = ap.parse_args()

    import torch
    import onnxruntime as ort
    torch.set_num_threads(args.threads)
    work = args.out or tempfile.mkdtemp(prefix="pixood-peers-")
    os.makedirs(work, exist_ok=True)
    results = {"machine": platform.processor() or platform.machine(), "threads": args.threads,
               "onnxruntime": ort.__version__, "torch": torch.__version__, "rows": []}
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
        ort_ms = median_ms(lambda: sess.run(None, {"pixel_values": xn}), args.warmup, args.iters)
        px_ms, rss, f32_out = run_pixood(args.pixood, mdir, image, w, args.threads, args.iters)
        bf_ms, _, bf_out = run_pixood(args.pixood, mdir, image, w, args.threads, args.iters, "bf16")
        f32, bf = np.load(f32_out), np.load(bf_out)
        row = {"model": family, "size": f"{w}x{h}", "onnxruntime_fp32_ms": ort_ms, "pixood_fp32_ms": px_ms,
               "ratio_fp32": px_ms / ort_ms, "pixood_bf16_ms": bf_ms, "ratio_bf16": bf_ms / ort_ms,
               "bf16_max_abs_err": float(np.abs(bf - f32).max()), "features_max_abs": float(np.abs(f32).max()),
               "pixood_peak_rss_mb": rss}
        if args.torch:
            with torch.no_grad():
                row["torch_fp32_ms"] = median_ms(lambda: model(x), 1, max(3, args.iters // 4))
                with torch.autocast("cpu", dtype=torch.bfloat16):
                    row["torch_bf16_ms"] = median_ms(lambda: model(x), 1, args.iters)
        results["rows"].append(row)
        print(json.dumps(row), flush=True)
    with open(os.path.join(work, "backbone_peers.json"), "w") as f:
        json.dump(results, f, indent=1)
    print(f"results: {os.path.join(work, 'backbone_peers.json')}")


if __name__ == "__main__":
    main()
