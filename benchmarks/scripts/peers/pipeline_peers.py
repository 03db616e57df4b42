#!/usr/bin/env python3
"""The whole PixOOD pipeline, side by side on this machine: ONNX Runtime, PyTorch, SciPy and pixood, same weights.

One run, one machine, one thread count:
  * a ViT-S backbone with random weights in transformers (Dinov2Model S/14, or DINOv3ViTModel S/16), saved as
    model.safetensors; `pixood random-model` makes the decoder, 19 x 1000 prototypes and the N-P model, and the
    .pixood file is rewritten to reference that same backbone file: every system runs the same weights;
  * ONNX Runtime CPU EP: the backbone alone, and backbone + decoder + prototype distances as one graph, in fp32
    and in the other precisions this ORT offers on a CPU (dynamic int8 quantisation, an fp16 export): each is
    measured, none assumed to help;
  * OpenVINO CPU plugin on the same two fp32 ONNX files, latency hint, --threads inference threads,
    INFERENCE_PRECISION_HINT f32 and bf16 (the note says which precision the plugin reports it runs: a CPU without
    bf16 instructions may run f32 whatever the hint);
  * PyTorch CPU, fp32 and bf16 autocast, the same two graphs;
  * the original SciPy scoring code path: per class two multivariate_normal.pdf calls and interp1d on the
    full-size calibration table (grid x grid nodes, as the original builds it) of the model's own Gaussians, on
    the (logit, sim) pairs the PyTorch graph produced for the frame;
  * pixood: `pixood bench --json` in fp32 and bf16 (stages side by side), on the same frame.
Peers are timed on the preprocessed input tensor (pixood's own, from `pixood features --dump-input`): like the
paper's figure, image loading and normalisation are excluded. Figures are medians over round-robin rounds
(pixood: the median of its rounds' p50).

Needs (PyPI): torch, transformers, safetensors, onnx, onnxruntime, openvino, numpy, scipy.
Usage: python benchmarks/scripts/peers/pipeline_peers.py --pixood build/pixood [--threads 2] [--iters 21] [--rounds 3]
           [--warmup 3] [--family dinov2|dinov3] [--grid 2000] [--pixood-baseline] [--out DIR]
The iterations are split into rounds in which every system takes its turn, so that bursts of other work on a
shared machine fall on all systems alike.
Prints a Markdown table (machine, command, date) and writes DIR/pipeline_peers.{md,json}.
"""
import argparse
import datetime
import json
import os
import platform
import shlex
import statistics
import subprocess
import sys
import tempfile


def parse():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pixood", required=True, help="the pixood binary (build/pixood)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--iters", type=int, default=21)
    ap.add_argument("--warmup", type=int, default=3, help="untimed runs of each system before each round's timing")
    ap.add_argument("--rounds", type=int, default=3,
                    help="split the iterations into rounds, each timing every system in turn (round robin)")
    ap.add_argument("--family", choices=["dinov2", "dinov3"], default="dinov2")
    ap.add_argument("--classes", type=int, default=19)
    ap.add_argument("--prototypes", type=int, default=1000)
    ap.add_argument("--label", type=int, default=640)
    ap.add_argument("--grid", type=int, default=2000, help="calibration grid of the SciPy tables (original: 2000)")
    ap.add_argument("--pixood-baseline", action="store_true", help="also run `pixood bench --baseline` (fp32)")
    ap.add_argument("--out", default=None, help="folder for models and results (default: a temp dir)")
    return ap.parse_args()


ARGS = parse()
for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ[var] = str(ARGS.threads)

import numpy as np  # noqa: E402

from peer_common import (OPENVINO_PRECISIONS, median_ms, np_score, np_table, openvino_session,  # noqa: E402
                         timings_ms, write_png_rgb8)


def write_frame_png(path, width=2048, height=1024):
    """A deterministic street-like RGB frame (sky, road, lane marks, mild noise), as a PNG (stdlib zlib)."""
    rng = np.random.default_rng(7)
    y, x = np.mgrid[0:height, 0:width].astype(np.float64)
    img = np.zeros((height, width, 3))
    horizon = height * 2 // 5
    t = y / horizon
    img[..., 0], img[..., 1], img[..., 2] = 110 + 90 * t, 150 + 70 * t, 220 + 20 * t
    depth = np.clip((y - horizon) / (height - horizon), 0, 1)
    half = (0.05 + 0.45 * depth) * width
    dx = np.abs(x - width / 2)
    below = y >= horizon
    road = below & (dx < half)
    img[below & ~road] = np.stack([70 + (x * 7 + y * 3) % 40, 110 + (x * 5 + y * 11) % 50, 60 + 0 * x], -1)[below & ~road]
    grey = 95 + 30 * depth
    img[road] = np.stack([grey, grey, grey + 5], -1)[road]
    lane = road & (np.abs(dx - 0.5 * half) < 2 + 6 * depth) & ((y // 24) % 2 == 0)
    img[lane] = 230
    img = np.clip(img + rng.integers(-8, 9, (height, width, 1)), 0, 255).astype(np.uint8)
    raw = b"".join(b"\x00" + img[r].tobytes() for r in range(height))
    write_png_rgb8(path, width, height, raw)


def run(cmd, **kw):
    res = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if res.returncode != 0:
        sys.exit(f"failed: {shlex.join(cmd)}\n{res.stdout}{res.stderr}")
    return res.stdout


def lscpu():
    info = {}
    try:
        for line in subprocess.run(["lscpu"], capture_output=True, text=True).stdout.splitlines():
            k, _, v = line.partition(":")
            info[k.strip()] = v.strip()
    except OSError:
        pass
    cores = int(info.get("Core(s) per socket", 0) or 0) * int(info.get("Socket(s)", 1) or 1)
    return info.get("Model name", platform.processor() or platform.machine()), cores, info.get("CPU(s)", "?")


def build_backbone(family):
    import torch
    from transformers import Dinov2Config, Dinov2Model, DINOv3ViTConfig, DINOv3ViTModel
    torch.manual_seed(0)
    if family == "dinov2":
        cfg = Dinov2Config(hidden_size=384, num_hidden_layers=12, num_attention_heads=6, intermediate_size=1536,
                           image_size=518, patch_size=14, layer_norm_eps=1e-6)
        return Dinov2Model(cfg).eval(), "dinov2_vits14", 0
    cfg = DINOv3ViTConfig(hidden_size=384, num_hidden_layers=12, num_attention_heads=6, intermediate_size=1536,
                          patch_size=16, num_register_tokens=4, layer_norm_eps=1e-5, rope_theta=100.0)
    return DINOv3ViTModel(cfg).eval(), "dinov3_vits16", 4


def make_pixood_model(work, arch, backbone_file):
    """`pixood random-model`, then the same file with its backbone replaced by a reference to backbone_file."""
    from safetensors import safe_open
    from safetensors.numpy import save_file
    embedded = os.path.join(work, "embedded.pixood")
    run([ARGS.pixood, "random-model", "--arch", arch, "--classes", str(ARGS.classes), "--prototypes",
         str(ARGS.prototypes), "--size", str(ARGS.label), "--out", embedded])
    with safe_open(embedded, "np") as f:
        meta = dict(f.metadata())
        tensors = {k: f.get_tensor(k) for k in f.keys() if not k.startswith("backbone.")}
    cfg = json.loads(meta["pixood"])
    cfg["backbone"].update({"source": "file", "path": os.path.relpath(backbone_file, work), "heads": 6})
    meta["pixood"] = json.dumps(cfg)
    path = os.path.join(work, "model.pixood")
    save_file(tensors, path, metadata=meta)
    os.remove(embedded)
    return path, cfg, tensors


def freeze_pos_embed(backbone, height, width):
    """DINOv2: the position grid resampled once for this input size (as pixood caches it per size), so that the
    exported graphs hold a constant instead of a bicubic Resize (which ORT cannot run in fp16)."""
    import torch
    emb = getattr(backbone, "embeddings", None)
    if emb is None or not hasattr(emb, "interpolate_pos_encoding") or not hasattr(emb, "position_embeddings"):
        return
    patch = backbone.config.patch_size
    tokens = 1 + (height // patch) * (width // patch)
    with torch.no_grad():
        fixed = emb.interpolate_pos_encoding(torch.zeros(1, tokens, emb.position_embeddings.shape[-1]), height, width)
    emb.interpolate_pos_encoding = lambda embeddings, h, w: fixed.to(embeddings.dtype)


def make_graphs(backbone, registers, cfg, tensors):
    """torch modules: the backbone's tapped features, and backbone + decoder + prototype distances."""
    import torch
    taps = cfg["backbone"]["taps"]
    norm = backbone.layernorm if hasattr(backbone, "layernorm") else backbone.norm
    prefix = 1 + registers
    layers = []
    for i, spec in enumerate(cfg["decoder"]):
        w = torch.from_numpy(tensors[f"decoder.{i}.weight"])
        lin = torch.nn.Linear(w.shape[1], w.shape[0], bias=spec["bias"])
        with torch.no_grad():
            lin.weight.copy_(w)
            if spec["bias"]:
                lin.bias.copy_(torch.from_numpy(tensors[f"decoder.{i}.bias"]))
        layers += [lin] + ([torch.nn.GELU()] if spec["activation"] == "gelu" else [])
    decoder = torch.nn.Sequential(*layers).eval()
    protos = [tensors[f"prototypes.{c}"] for c in range(len(cfg["classes"]))]
    k = protos[0].shape[0]
    if any(p.shape[0] != k for p in protos):
        sys.exit("prototype counts differ per class: the graph below assumes equal K")
    mu = torch.from_numpy(np.concatenate(protos))  # [C*K, D]
    slope = cfg["similarity"]["slope"]

    backbone.requires_grad_(False)
    decoder.requires_grad_(False)

    class Features(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.backbone = backbone  # submodules, so that tracing sees parameters, not constants
            self.norm = norm

        def forward(self, x):
            hs = self.backbone(pixel_values=x, output_hidden_states=True).hidden_states
            return torch.cat([self.norm(hs[t + 1])[:, prefix:, :] for t in taps], -1)[0]  # [P, L*D]

    class Head(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.features = Features()
            self.decoder = decoder
            self.register_buffer("mu", mu)
            self.register_buffer("mu_sq", (mu * mu).sum(1))

        def forward(self, x):
            f = self.features(x)
            logits = self.decoder(f)  # [P, C]
            e = f[:, -mu.shape[1]:]  # the last tap [P, D]
            d2 = (e * e).sum(1, keepdim=True) - 2.0 * (e @ self.mu.T) + self.mu_sq[None, :]
            dist = d2.view(e.shape[0], -1, k).amin(-1).clamp_min(0).sqrt()  # [P, C]
            return logits, 1.0 / (1.0 + slope * dist)

    return Features().eval(), Head().eval()


def ort_variants(work, head, features, x, threads):
    """ONNX exports of both graphs: fp32, dynamic int8, fp16; a session per variant that this ORT can run."""
    import onnxruntime as ort
    import torch
    xt = torch.from_numpy(x)
    paths = {}
    for name, module, outs in (("features", features, ["features"]), ("head", head, ["logits", "sims"])):
        p = os.path.join(work, f"{name}_fp32.onnx")
        torch.onnx.export(module, (xt,), p, input_names=["x"], output_names=outs, opset_version=17, dynamo=False)
        paths[(name, "fp32")] = p
    notes = {}
    try:
        from onnxruntime.quantization import QuantType, quantize_dynamic
        for name in ("features", "head"):
            p = os.path.join(work, f"{name}_int8.onnx")
            quantize_dynamic(paths[(name, "fp32")], p, weight_type=QuantType.QInt8)
            paths[(name, "int8 dynamic")] = p
    except Exception as e:  # noqa: BLE001 - report and go on
        notes["int8 dynamic"] = f"quantisation failed: {e}"
    try:
        import onnx
        from onnxruntime.transformers.float16 import convert_float_to_float16
        for name in ("features", "head"):
            p = os.path.join(work, f"{name}_fp16.onnx")
            onnx.save(convert_float_to_float16(onnx.load(paths[(name, "fp32")]), keep_io_types=True), p)
            paths[(name, "fp16")] = p
    except Exception as e:  # noqa: BLE001
        notes["fp16"] = f"conversion failed: {e}"
    sessions = {}
    for key, p in paths.items():
        so = ort.SessionOptions()
        so.intra_op_num_threads = threads
        so.inter_op_num_threads = 1
        try:
            sessions[key] = ort.InferenceSession(p, so, providers=["CPUExecutionProvider"])
        except Exception as e:  # noqa: BLE001
            notes[key[1]] = f"session failed: {str(e)[:200]}"
    return sessions, notes


def scipy_scoring(tensors, cfg, logits, sims, grid_n):
    """The original's eval_neyman_pearson_task on full-size tables of the model's Gaussians; median ms."""
    from scipy.stats import multivariate_normal
    means, covs, ood_cov = tensors["np.class_mean"], tensors["np.class_cov"], tensors["np.ood_cov"]
    lut = cfg["lut"]
    grid = np.stack(np.meshgrid(np.linspace(lut["logit_min"], lut["logit_max"], grid_n),
                                np.linspace(0.0, 1.0, grid_n)), -1).reshape(-1, 2)
    p_ood = multivariate_normal.pdf(grid, mean=np.zeros(2), cov=ood_cov, allow_singular=True)
    tables = [np_table(multivariate_normal.pdf(grid, mean=means[c], cov=covs[c], allow_singular=True), p_ood)
              for c in range(means.shape[0])]
    points = len(tables[0].x)

    def score():
        return np_score(logits, sims, means, covs, ood_cov, tables)

    return median_ms(score, 2, max(ARGS.iters, 21)), points


def pixood_bench(model, image, precision, out_json, iters, baseline=False):
    cmd = [ARGS.pixood, "bench", "--model", model, "--image", image, "--iters", str(iters), "--warmup",
           str(ARGS.warmup), "--threads", str(ARGS.threads), "--precision", precision, "--energy", "none",
           "--json", out_json]
    if baseline:
        cmd.append("--baseline")
    run(cmd, env=dict(os.environ, OMP_NUM_THREADS=str(ARGS.threads)))
    with open(out_json) as f:
        return json.load(f), shlex.join(cmd)


def fmt_ms(v):
    return "–" if v is None else (f"{v:.1f}" if v >= 10 else f"{v:.2f}")


def main():
    import onnxruntime as ort
    import scipy
    import torch
    torch.set_num_threads(ARGS.threads)
    work = ARGS.out or tempfile.mkdtemp(prefix="pixood-pipeline-peers-")
    os.makedirs(work, exist_ok=True)
    started = datetime.datetime.now().astimezone()
    load_before = os.getloadavg()[0]

    backbone, arch, registers = build_backbone(ARGS.family)
    bdir = os.path.join(work, "backbone")
    backbone.save_pretrained(bdir, safe_serialization=True)
    model, cfg, tensors = make_pixood_model(work, arch, os.path.join(bdir, "model.safetensors"))
    image = os.path.join(work, "frame.png")
    write_frame_png(image)

    # pixood's preprocessed input (resize + normalise of the frame) is every peer's input; its features check
    # that all systems run the same weights.
    feats_npy, x_npy = os.path.join(work, "features.npy"), os.path.join(work, "input.npy")
    run([ARGS.pixood, "features", "--backbone", os.path.join(bdir, "model.safetensors"), "--image", image, "--size",
         str(ARGS.label), "--taps", ",".join(map(str, cfg["backbone"]["taps"])), "--out", feats_npy,
         "--dump-input", x_npy, "--threads", str(ARGS.threads)])
    x = np.load(x_npy)[None].astype(np.float32)  # [1, 3, H, W]
    freeze_pos_embed(backbone, x.shape[2], x.shape[3])
    features, head = make_graphs(backbone, registers, cfg, tensors)
    xt = torch.from_numpy(x)
    with torch.inference_mode():
        ref_logits, ref_sims = (t.numpy() for t in head(xt))
        ref_feats = features(xt).numpy()
    px_feats = np.load(feats_npy)  # [L, h, w, D]
    L, h, w, D = px_feats.shape
    px_feats = px_feats.transpose(1, 2, 0, 3).reshape(h * w, L * D)
    feat_dev = float(np.max(np.abs(px_feats - ref_feats)) / np.max(np.abs(ref_feats)))

    def dev(logits):
        return float(np.max(np.abs(logits - ref_logits)) / np.max(np.abs(ref_logits)))

    # Every system as (name, precision) -> {"features": fn, "head": fn}; a variant that fails is noted instead.
    sessions, notes = ort_variants(work, head, features, x, ARGS.threads)
    peers, devs = {}, {}
    for prec in ("fp32", "int8 dynamic", "fp16"):
        fs, hs = sessions.get(("features", prec)), sessions.get(("head", prec))
        key = ("ONNX Runtime CPU EP", prec)
        if fs is None or hs is None:
            notes[key] = notes.get(prec, "not run")
            continue
        try:
            devs[key] = dev(hs.run(None, {"x": x})[0])
            fs.run(None, {"x": x})
            peers[key] = {"features": lambda fs=fs: fs.run(None, {"x": x}), "head": lambda hs=hs: hs.run(None, {"x": x})}
        except Exception as e:  # noqa: BLE001 - a variant this ORT cannot run is reported, not fatal
            notes[key] = f"run failed: {str(e)[:160]}"
    ov_version = "not run"
    for prec in OPENVINO_PRECISIONS:
        # The same fp32 ONNX files as ONNX Runtime's; the precision hint picks f32 or bf16 inference.
        key = ("OpenVINO CPU", f"{prec} hint")
        try:
            fs, effective, ov_version = openvino_session(os.path.join(work, "features_fp32.onnx"), prec, ARGS.threads)
            hs, _, _ = openvino_session(os.path.join(work, "head_fp32.onnx"), prec, ARGS.threads)
            devs[key] = dev(hs({"x": x})[0])
            peers[key] = {"features": lambda fs=fs: fs({"x": x}), "head": lambda hs=hs: hs({"x": x})}
            notes[key] = f"runs {effective}"
        except Exception as e:  # noqa: BLE001 - reported, not fatal
            notes[key] = f"failed: {str(e)[:160]}"
    for prec in ("fp32", "bf16 autocast"):
        def in_mode(fn, bf16=prec != "fp32"):
            def call():
                with torch.inference_mode(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
                    return fn(xt)
            return call
        key = ("PyTorch CPU", prec)
        devs[key] = dev(in_mode(head)()[0].float().numpy())
        peers[key] = {"features": in_mode(features), "head": in_mode(head)}

    # Round robin: each round times every system for its share of the iterations, so that a burst of other work
    # on a shared machine hurts them alike instead of whichever happened to run then.
    per_round = max(1, -(-ARGS.iters // ARGS.rounds))
    times = {key: {"features": [], "head": []} for key in peers}
    pixood_runs = {"fp32": [], "bf16": []}
    commands = []
    for rnd in range(ARGS.rounds):
        for key, fns in peers.items():
            for graph in ("features", "head"):
                times[key][graph] += timings_ms(fns[graph], ARGS.warmup, per_round)
        for prec in ("fp32", "bf16"):
            j, cmd = pixood_bench(model, image, prec, os.path.join(work, f"pixood_{prec}_{rnd}.json"), per_round,
                                  baseline=ARGS.pixood_baseline and prec == "fp32")
            pixood_runs[prec].append(j)
            if rnd == 0:
                commands.append(cmd)
        print(f"round {rnd + 1}/{ARGS.rounds} done", flush=True)

    rows = []
    order = [("ONNX Runtime CPU EP", p) for p in ("fp32", "int8 dynamic", "fp16")]
    order += [("OpenVINO CPU", f"{p} hint") for p in OPENVINO_PRECISIONS]
    order += [("PyTorch CPU", "fp32"), ("PyTorch CPU", "bf16 autocast")]
    for key in order:
        if key not in peers:
            rows.append({"system": key[0], "precision": key[1], "note": notes.get(key, "not run")})
            continue
        t = times[key]
        rows.append({"system": key[0], "precision": key[1], "backbone": statistics.median(t["features"]),
                     "backbone_min": min(t["features"]), "head": statistics.median(t["head"]), "dev": devs[key]})
        if key in notes:
            rows[-1]["note"] = notes[key]

    scipy_ms, points = scipy_scoring(tensors, cfg, ref_logits.astype(np.float32), ref_sims.astype(np.float32), ARGS.grid)
    rows.append({"system": "SciPy (original scoring code path)", "precision": "float64", "scoring": scipy_ms,
                 "note": f"{ARGS.grid}x{ARGS.grid} grid, {points} table points (class 0)"})

    def pixood_row(system, prec, runs, part):
        """The median over rounds of each round's p50, and the fastest backbone frame of all rounds."""
        parts = [j[part] if part else j for j in runs]

        def p50(stage):
            return statistics.median(r["stages"][stage]["p50_ms"] for r in parts)

        row = {"system": system, "precision": prec, "backbone": p50("backbone"),
               "backbone_min": min(r["stages"]["backbone"]["min_ms"] for r in parts),
               "head": p50("backbone") + p50("decoder") + p50("prototypes"), "scoring": p50("scoring"),
               "upsample": p50("upsample"),
               "end_to_end": statistics.median(r["end_to_end"]["p50_ms"] for r in parts),
               "whole": statistics.median(r["end_to_end_whole_frame"]["p50_ms"] for r in parts)}
        if not part:
            row["gflops"] = runs[0]["flops"]["backbone_gflop"] * 1e3 / row["backbone"]
        return row

    for prec in ("fp32", "bf16"):
        rows.append(pixood_row("pixood", prec, pixood_runs[prec], None))
        if "baseline" in pixood_runs[prec][0]:
            rows.append(pixood_row("pixood --baseline (original structure)", prec, pixood_runs[prec], "baseline"))
    for r in rows:
        print(json.dumps(r), flush=True)

    load_after = os.getloadavg()[0]
    model_name, cores, cpus = lscpu()
    others = [r for r in rows if r["system"].startswith("ONNX") and r["precision"] != "fp32" and "backbone" in r]
    if others:
        best = min(others, key=lambda r: r["backbone"])
        best["note"] = (best.get("note", "") + " fastest ORT precision after fp32 (measured)").strip()
    ort_fp32 = next((r["backbone"] for r in rows if r["system"].startswith("ONNX") and r["precision"] == "fp32"
                     and "backbone" in r), None)
    # Each row against OpenVINO with the matching hint: bf16 rows against its bf16 hint, the others against f32.
    ov = {p: r["backbone"] for p in OPENVINO_PRECISIONS for r in rows
          if r["system"].startswith("OpenVINO") and r["precision"] == f"{p} hint" and "backbone" in r}
    lines = [
        f"## PixOOD pipeline peers, {started.strftime('%Y-%m-%d %H:%M %Z')}",
        "",
        f"- machine: {model_name}, {cores} cores ({cpus} CPUs), {ARGS.threads} thread(s) for every system",
        f"- load average (1 min): {load_before:.2f} at the start, {load_after:.2f} at the end (the systems' own "
        f"{ARGS.threads} threads count toward the end figure; a start above "
        f"{0.5 * (os.cpu_count() or 1):.1f} means other work was running)",
        f"- command: `{shlex.join([sys.executable] + sys.argv)}`",
        f"- pixood, each round: `{commands[0]}` (and `--precision bf16`)",
        f"- versions: torch {torch.__version__}, onnxruntime {ort.__version__}, openvino {ov_version}, "
        f"numpy {np.__version__}, "
        f"scipy {scipy.__version__}, python {platform.python_version()}",
        f"- model: {arch} random weights (same file for every system), {ARGS.classes} classes x {ARGS.prototypes} "
        f"prototypes; frame 2048x1024 -> {x.shape[3]}x{x.shape[2]} ({h * w} patches)",
        f"- same weights: pixood features vs PyTorch fp32 on the same input, max |diff| / max |ref| = {feat_dev:.2e}",
        f"- ms: median of {ARGS.rounds} x {per_round} runs after {ARGS.warmup} warm-up per round, the systems taking "
        "turns each round (pixood: the median of its rounds' p50); '(min)' the fastest backbone run (the least "
        "disturbed by other processes); 'head' = backbone + decoder + prototype distances; 'dev' = max |logits - "
        "PyTorch fp32| / max |logits|",
        "",
        "| system | precision | backbone | (min) | vs ORT fp32 | vs OpenVINO (same precision hint) | head | "
        "N-P scoring | upsample | end to end (paper) | whole frame | dev | note |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        ratio = f"{r['backbone'] / ort_fp32:.2f}x" if ort_fp32 and r.get("backbone") else "–"
        ov_ref = ov.get("bf16" if "bf16" in r["precision"] else "f32")
        ov_ratio = f"{r['backbone'] / ov_ref:.2f}x" if ov_ref and r.get("backbone") else "–"
        note = r.get("note", "")
        if "gflops" in r:
            note = f"backbone {r['gflops']:.0f} GFLOP/s"
        d = f"{r['dev']:.1e}" if "dev" in r else "–"
        lines.append(f"| {r['system']} | {r['precision']} | {fmt_ms(r.get('backbone'))} | "
                     f"{fmt_ms(r.get('backbone_min'))} | {ratio} | {ov_ratio} | "
                     f"{fmt_ms(r.get('head'))} | {fmt_ms(r.get('scoring'))} | {fmt_ms(r.get('upsample'))} | "
                     f"{fmt_ms(r.get('end_to_end'))} | {fmt_ms(r.get('whole'))} | {d} | {note} |")
    table = "\n".join(lines) + "\n"
    print(table)
    with open(os.path.join(work, "pipeline_peers.md"), "w") as f:
        f.write(table)
    with open(os.path.join(work, "pipeline_peers.json"), "w") as f:
        json.dump({"date": started.isoformat(), "machine": model_name, "cores": cores, "threads": ARGS.threads,
                   "command": sys.argv, "rows": rows, "feature_dev": feat_dev,
                   "load_average_1min": [load_before, load_after]}, f, indent=1)
    print(f"results: {work}")


if __name__ == "__main__":
    main()
