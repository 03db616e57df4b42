#!/usr/bin/env python3
"""Every figure of the int8 / thread-scaling comparison in one command: pixood fp32, bf16 and int8 against ONNX
Runtime (fp32 and quantize_dynamic int8), OpenVINO (f32 and NNCF int8) and PyTorch fp32, at 1 and 2 threads, on an
idle machine and under a background load of busy processes, round robin; plus pixood's whole frame (fp32, int8).

Models: the random-weight ViT-S of backbone_peers.py in transformers (DINOv2 ViT-S/14 at 630x308 = 991 tokens and
DINOv3 ViT-S/16 at 640x320 = 805 tokens: label 640 of a 2048x1024 frame), saved as model.safetensors (pixood) and
exported to ONNX (the peers). ONNX Runtime int8: onnxruntime.quantization.quantize_dynamic (QInt8 weights, dynamic
per-tensor activations). OpenVINO int8: nncf.quantize of the ONNX model (post-training, model_type TRANSFORMER,
calibrated on the frames' preprocessed inputs from `pixood features --dump-input`; the timed input is the first).
pixood: `pixood features --repeat N` (forward only, its own median), the same input size.

Conditions (--conditions): "idle" (nothing started by the script; the 1-minute load average before and after is
recorded) and "loadN": N busy processes (`while True: pass`) started for the duration. In each condition, for each
thread count, every system runs --iters timed forwards split over --rounds, taking turns. Ratios compare medians of
the same condition and thread count. Whole frame: `pixood bench` of `pixood random-model` (19 classes x 1000
prototypes) at label 640 on a generated 2048x1024 frame, fp32 and int8: p50 of the inference (end to end) and of
the whole frame (decode included).

Needs (PyPI, benchmarks/scripts/peers/requirements-int8.txt): torch, transformers, safetensors, onnx, onnxruntime,
openvino, nncf, numpy. Usage:
  python benchmarks/scripts/peers/int8_peers.py --pixood build/pixood [--threads 1,2] [--conditions idle,load2] [--iters 12]
      [--rounds 3] [--families dinov2,dinov3] [--calibration-frames 8] [--out DIR]
"""
import argparse
import json
import os
import platform
import shlex
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from background_load import background_load, check_condition, load1
from backbone_peers import build_model, run_pixood, write_png
from peer_common import openvino_session, timings_ms

PIXOOD_PRECISIONS = ("fp32", "bf16", "int8")


def calibration_inputs(pixood, mdir, w, h, count):
    """Preprocessed [1, 3, H, W] inputs of `count` frames by pixood itself: the timed frame, then noise frames with
    bars (deterministic)."""
    from peer_common import write_png_rgb8
    out = []
    for i in range(count):
        img = os.path.join(mdir, "frame.png" if i == 0 else f"calib_{i}.png")
        if i > 0:
            arr = np.random.default_rng(i).integers(0, 256, (h, w, 3), dtype=np.uint8)
            arr[:, :, 1] = (np.arange(w)[None, :] * (i + 3)) % 256
            write_png_rgb8(img, w, h, b"".join(b"\0" + arr[y].tobytes() for y in range(h)))
        npy = os.path.join(mdir, f"calib_{i}.npy")
        res = subprocess.run([pixood, "features", "--backbone", os.path.join(mdir, "model.safetensors"), "--image",
                              img, "--size", str(w), "--out", os.path.join(mdir, "calib_f.npy"), "--dump-input", npy],
                             capture_output=True, text=True)
        if res.returncode != 0:
            sys.exit(f"pixood features --dump-input failed: {res.stderr}")
        out.append(np.load(npy)[None].astype(np.float32))
    return out


def nncf_int8(onnx_path, calib):
    """OpenVINO's int8 model of the ONNX file: NNCF post-training quantization calibrated on `calib`."""
    import nncf
    import openvino as ov
    return nncf.quantize(ov.Core().read_model(onnx_path), nncf.Dataset([{"pixel_values": c} for c in calib]),
                         model_type=nncf.ModelType.TRANSFORMER, subset_size=len(calib)), nncf.__version__


def peers_for(onnx_path, int8_path, calib, threads, use_torch, model, qmodel, nncf_version):
    import onnxruntime as ort
    x = calib[0]
    peers, notes = {}, {}
    for name, path in (("onnxruntime_fp32", onnx_path), ("onnxruntime_int8", int8_path)):
        so = ort.SessionOptions()
        so.intra_op_num_threads = threads
        so.inter_op_num_threads = 1
        sess = ort.InferenceSession(path, so, providers=["CPUExecutionProvider"])
        peers[name] = lambda sess=sess: sess.run(None, {"pixel_values": x})
    run, effective, _ = openvino_session(onnx_path, "f32", threads)
    peers["openvino_f32"] = lambda run=run: run({"pixel_values": x})
    notes["openvino_f32"] = effective
    run8, _, _ = openvino_session(None, "f32", threads, model=qmodel)
    peers["openvino_int8"] = lambda run8=run8: run8({"pixel_values": x})
    notes["openvino_int8"] = f"nncf {nncf_version}, {len(calib)} calibration frames"
    if use_torch:
        import torch
        xt = torch.from_numpy(x)

        def torch_fp32():
            torch.set_num_threads(threads)
            with torch.inference_mode():
                return model(xt)
        peers["torch_fp32"] = torch_fp32
    return peers, notes


def pixood_frame(pixood, work, label, threads, precision, iters, warmup):
    model = os.path.join(work, "frame_model.pixood")
    if not os.path.exists(model):
        subprocess.run([pixood, "random-model", "--arch", "dinov2_vits14", "--classes", "19", "--prototypes", "1000",
                        "--size", str(label), "--out", model], check=True, capture_output=True)
    out = os.path.join(work, f"frame_{precision}_{threads}.json")
    cmd = [pixood, "bench", "--model", model, "--size", str(label), "--iters", str(iters), "--warmup", str(warmup),
           "--threads", str(threads), "--precision", precision, "--energy", "none", "--json", out]
    subprocess.run(cmd, check=True, capture_output=True)
    with open(out) as f:
        j = json.load(f)
    return j["end_to_end"]["p50_ms"], j["end_to_end_whole_frame"]["p50_ms"], shlex.join(cmd)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pixood", required=True)
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--conditions", default="idle,load2", help="idle and/or loadN (N busy processes)")
    ap.add_argument("--iters", type=int, default=12, help="timed runs of each system per condition and thread count")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--warmup", type=int, default=2)
    ap.add_argument("--families", default="dinov2,dinov3")
    ap.add_argument("--calibration-frames", type=int, default=8)
    ap.add_argument("--frame-iters", type=int, default=10, help="pixood bench iterations of the whole frame")
    ap.add_argument("--no-torch", action="store_true")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()

    import onnxruntime as ort
    import torch
    from onnxruntime.quantization import QuantType, quantize_dynamic
    work = args.out or tempfile.mkdtemp(prefix="pixood-int8-peers-")
    os.makedirs(work, exist_ok=True)
    threads_list = [int(t) for t in args.threads.split(",")]
    per_round = max(1, -(-args.iters // args.rounds))
    lscpu = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
    res = {"command": shlex.join([sys.executable] + sys.argv), "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
           "machine": platform.processor() or platform.machine(), "lscpu": lscpu, "onnxruntime": ort.__version__,
           "torch": torch.__version__, "iters_per_round": per_round, "rounds": args.rounds, "rows": [], "frame": []}
    import openvino as ov
    res["openvino"] = ov.get_version()
    models = {}
    for family in args.families.split(","):
        model, (h, w) = build_model(family)
        mdir = os.path.join(work, family)
        model.save_pretrained(mdir, safe_serialization=True)
        write_png(os.path.join(mdir, "frame.png"), w, h)
        calib = calibration_inputs(args.pixood, mdir, w, h, args.calibration_frames)
        onnx_path = os.path.join(mdir, "model.onnx")
        torch.onnx.export(model, (torch.from_numpy(calib[0]),), onnx_path, input_names=["pixel_values"],
                          output_names=["last_hidden_state"], opset_version=17, dynamo=False)
        int8_path = os.path.join(mdir, "model_int8.onnx")
        quantize_dynamic(onnx_path, int8_path, weight_type=QuantType.QInt8)
        models[family] = (model, mdir, w, h, calib, onnx_path, int8_path) + nncf_int8(onnx_path, calib)
    for condition in args.conditions.split(","):
        check_condition(condition, "int8_peers.py")
        with background_load(condition):
            for family, (model, mdir, w, h, calib, onnx_path, int8_path, qmodel, nncf_version) in models.items():
                for threads in threads_list:
                    row = {"model": family, "size": f"{w}x{h}", "threads": threads, "condition": condition,
                           "load_before": load1()}
                    torch.set_num_threads(threads)
                    peers, notes = peers_for(onnx_path, int8_path, calib, threads, not args.no_torch, model, qmodel,
                                             nncf_version)
                    row["notes"] = notes
                    times = {k: [] for k in peers}
                    pix = {p: [] for p in PIXOOD_PRECISIONS}
                    for rnd in range(args.rounds):
                        for name, fn in peers.items():
                            times[name] += timings_ms(fn, args.warmup if rnd == 0 else 1, per_round)
                        for prec in PIXOOD_PRECISIONS:
                            ms, _, _ = run_pixood(args.pixood, mdir, os.path.join(mdir, "frame.png"), w, threads,
                                                  per_round, prec)
                            pix[prec].append(ms)
                        print(f"{condition} {family} t={threads}: round {rnd + 1}/{args.rounds}", flush=True)
                    for name, ts in times.items():
                        row[f"{name}_ms"] = statistics.median(ts)
                    for prec, ts in pix.items():
                        row[f"pixood_{prec}_ms"] = statistics.median(ts)
                    row["load_after"] = load1()
                    res["rows"].append(row)
                    save(work, res)  # after every cell: a long run that is stopped keeps what it measured
            for threads in threads_list:
                for prec in ("fp32", "int8"):
                    e2e, whole, cmd = pixood_frame(args.pixood, work, 640, threads, prec, args.frame_iters,
                                                   args.warmup)
                    res["frame"].append({"condition": condition, "threads": threads, "precision": prec,
                                         "end_to_end_p50_ms": e2e, "whole_frame_p50_ms": whole, "command": cmd,
                                         "load": load1()})
                    save(work, res)
    print(save(work, res))


def save(work, res):
    with open(os.path.join(work, "int8_peers.json"), "w") as f:
        json.dump(res, f, indent=1)
    md = report(res)
    with open(os.path.join(work, "int8_peers.md"), "w") as f:
        f.write(md)
    return md


def report(res):
    def ms(v):
        return "–" if v is None else f"{v:.1f}"

    def ratio(a, b):
        return "–" if a is None or b is None else f"{a / b:.2f}"

    lines = [f"`{res['command']}` ({res['date']}; ONNX Runtime {res['onnxruntime']}, OpenVINO {res['openvino']}, "
             f"PyTorch {res['torch']}; {res['rounds']} rounds x {res['iters_per_round']} runs, medians)", ""]
    systems = ["onnxruntime_fp32", "onnxruntime_int8", "openvino_f32", "openvino_int8", "torch_fp32",
               "pixood_fp32", "pixood_bf16", "pixood_int8"]
    lines.append("| condition | model | threads | load before → after | " + " | ".join(systems) +
                 " | int8 / fp32 (pixood) | pixood int8 / OpenVINO int8 | pixood fp32 / min(ORT, OV) fp32 |")
    lines.append("|" + "---|" * (4 + len(systems) + 3))
    by_key = {}
    for r in res["rows"]:
        by_key[(r["condition"], r["model"], r["threads"])] = r
        fp32_peer = min(r["onnxruntime_fp32_ms"], r["openvino_f32_ms"])
        lines.append(f"| {r['condition']} | {r['model']} {r['size']} | {r['threads']} | {r['load_before']:.1f} → "
                     f"{r['load_after']:.1f} | " + " | ".join(ms(r.get(f"{s}_ms")) for s in systems) +
                     f" | {ratio(r['pixood_int8_ms'], r['pixood_fp32_ms'])} | "
                     f"{ratio(r['pixood_int8_ms'], r['openvino_int8_ms'])} | {ratio(r['pixood_fp32_ms'], fp32_peer)} |")
    lines += ["", "Thread scaling (1-thread median / 2-thread median; above 1 = 2 threads faster):", "",
              "| condition | model | " + " | ".join(systems) + " |", "|" + "---|" * (2 + len(systems))]
    for (cond, model, t), r in by_key.items():
        one = by_key.get((cond, model, 1))
        if t != 2 or one is None:
            continue
        lines.append(f"| {cond} | {model} | " +
                     " | ".join(ratio(one.get(f"{s}_ms"), r.get(f"{s}_ms")) for s in systems) + " |")
    lines += ["", "Whole frame, pixood bench at label 640 (p50 ms):", "",
              "| condition | threads | precision | inference | whole frame | load |", "|---|---|---|---|---|---|"]
    for f in res["frame"]:
        lines.append(f"| {f['condition']} | {f['threads']} | {f['precision']} | {ms(f['end_to_end_p50_ms'])} | "
                     f"{ms(f['whole_frame_p50_ms'])} | {f['load']:.1f} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
