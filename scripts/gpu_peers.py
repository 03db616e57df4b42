#!/usr/bin/env python3
"""The device check's Python half (scripts/device_check.sh): PyTorch peers of pixood's CUDA backend on the same
GPU and the same network input, map comparisons, and the report.

  gpu_peers.py torch --out FILE.json [--width 1280 --height 640 --label 640] [--iters N]
      The official-layout DINOv2 ViT-S/14 (random weights, fp16, attention through
      torch.nn.functional.scaled_dot_product_attention) on pixood's network input for that frame and label (the
      long side resized to the label, both sides floored to whole patches: 22 x 45 patches, 991 tokens for
      1280x640 at 640): eager, and a CUDA-graph replay of eager; the original's head (torch.cdist, per-class
      minimum). Timed with CUDA events; the JSON is written before anything slower is tried.
  gpu_peers.py compile --out FILE.json [same sizes]
      torch.compile (mode max-autotune-no-cudagraphs) of the same model, run by device_check.sh in a child process
      under a hard timeout, so that a slow compile loses only this figure.
  gpu_peers.py frame --out FILE.png [--width 1280 --height 640]
      A deterministic RGB test frame as PNG (standard library only).
  gpu_peers.py compare --ref CPU.npy --out FILE.json NAME=MAP.npy ...
      Each map against the reference map: max |diff| and the average precision with which it recovers the
      reference's top decile (the pixels the reference ranks highest).
  gpu_peers.py tests --binary TESTS --filter GTEST_FILTER --out DIR
      The gtest cases the filter selects, one process per test suite (a sticky device fault in one suite cannot
      fail the others), each writing DIR/SUITE.json.
  gpu_peers.py libs
      The folders of libcublasLt.so.* and libcudnn.so.9 in this Python's NVIDIA wheels (nvidia/cu13/lib,
      nvidia/*/lib), one per line.
  gpu_peers.py report --dir WORK --out OUTDIR [--emulated]
      Reads what device_check.sh left in WORK so far and writes OUTDIR/device_check.json and .md (run after
      every step: the report is complete up to the last finished step).

--dry-run (torch, compile, frame, report) parses the arguments, says what it would do and imports nothing that
needs a GPU.
"""
import argparse
import glob
import json
import math
import os
import statistics
import struct
import sys
import time
import zlib

PATCH = 14


def parse(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="verb", required=True)
    for verb in ("torch", "compile"):
        t = sub.add_parser(verb, help="time the PyTorch peers" if verb == "torch" else "time torch.compile (child)")
        t.add_argument("--out", required=True, help="JSON file to write")
        t.add_argument("--width", type=int, default=1280, help="input frame width (the issue's 2:1 frame)")
        t.add_argument("--height", type=int, default=640)
        t.add_argument("--label", type=int, default=640, help="resolution label: the long side after resizing")
        t.add_argument("--iters", type=int, default=200, help="timed iterations per configuration")
        t.add_argument("--warmup", type=int, default=20)
        t.add_argument("--classes", type=int, default=19)
        t.add_argument("--prototypes", type=int, default=1000, help="prototypes per class (the head baseline)")
        t.add_argument("--dry-run", action="store_true")
    fr = sub.add_parser("frame", help="write the test frame (PNG)")
    fr.add_argument("--out", required=True)
    fr.add_argument("--width", type=int, default=1280)
    fr.add_argument("--height", type=int, default=640)
    fr.add_argument("--dry-run", action="store_true")
    c = sub.add_parser("compare", help="compare anomaly maps (.npy) with a reference map")
    c.add_argument("--ref", required=True)
    c.add_argument("--out", required=True)
    c.add_argument("maps", nargs="*", help="NAME=PATH.npy")
    sub.add_parser("libs", help="print the NVIDIA wheels' library folders (cuBLASLt, cuDNN)")
    ts = sub.add_parser("tests", help="run gtest cases one process per suite")
    ts.add_argument("--binary", required=True)
    ts.add_argument("--filter", required=True)
    ts.add_argument("--out", required=True)
    ts.add_argument("--timeout", type=float, default=120, help="seconds per suite")
    ts.add_argument("--ld-path", default="", help="LD_LIBRARY_PATH for the test binary only")
    r = sub.add_parser("report", help="write device_check.json and .md from a device run's files")
    r.add_argument("--dir", required=True)
    r.add_argument("--out", help="where to write (default: --dir)")
    r.add_argument("--emulated", action="store_true", help="a cuda-emu run: its times are the emulation's")
    r.add_argument("--dry-run", action="store_true")
    a = ap.parse_args(argv)
    if a.verb in ("torch", "compile") and (a.iters < 1 or a.warmup < 0):
        ap.error("--iters must be >= 1 and --warmup >= 0")
    return a


def grid_for(width, height, label, patch=PATCH):
    """pixood's sizing (model/input_size.cpp target_size, paper rounding): the long side becomes the label floored
    to whole patches, the short side is scaled alike and floored to whole patches. Returns (rows, cols) of patches."""
    tall = height > width
    long_side, short_side = (height, width) if tall else (width, height)
    short_out = patch * math.floor((short_side / (long_side / label)) / patch)
    long_out = patch * math.floor(label / patch)
    h, w = (long_out, short_out) if tall else (short_out, long_out)
    return h // patch, w // patch


def summary(times_ms):
    s = sorted(times_ms)
    pick = lambda q: s[min(len(s) - 1, int(q * len(s)))]
    return {"mean_ms": statistics.fmean(s), "p50_ms": pick(0.5), "p90_ms": pick(0.9), "p99_ms": pick(0.99),
            "max_ms": s[-1], "iters": len(s)}


def vit_s14(torch, tokens_hw):
    """The official DINOv2 ViT-S/14 layout (random weights), attention via SDPA."""
    nn, F = torch.nn, torch.nn.functional
    D, H, depth = 384, 6, 12

    class Block(nn.Module):
        def __init__(self):
            super().__init__()
            self.norm1, self.norm2 = nn.LayerNorm(D, eps=1e-6), nn.LayerNorm(D, eps=1e-6)
            self.attn = nn.Module()
            self.attn.qkv, self.attn.proj = nn.Linear(D, 3 * D), nn.Linear(D, D)
            self.ls1, self.ls2 = nn.Parameter(torch.rand(D)), nn.Parameter(torch.rand(D))
            self.mlp = nn.Module()
            self.mlp.fc1, self.mlp.fc2 = nn.Linear(D, 4 * D), nn.Linear(4 * D, D)

        def forward(self, x):
            B, N, _ = x.shape
            q, k, v = self.attn.qkv(self.norm1(x)).view(B, N, 3, H, D // H).permute(2, 0, 3, 1, 4)
            a = F.scaled_dot_product_attention(q, k, v).transpose(1, 2).reshape(B, N, D)
            x = x + self.ls1 * self.attn.proj(a)
            return x + self.ls2 * self.mlp.fc2(F.gelu(self.mlp.fc1(self.norm2(x))))

    class ViT(nn.Module):
        def __init__(self):
            super().__init__()
            self.patch_embed = nn.Module()
            self.patch_embed.proj = nn.Conv2d(3, D, PATCH, PATCH)
            self.cls_token = nn.Parameter(torch.randn(1, 1, D) * 0.02)
            gh, gw = tokens_hw
            self.pos_embed = nn.Parameter(torch.randn(1, 1 + gh * gw, D) * 0.02)  # pre-interpolated to the grid
            self.blocks = nn.ModuleList(Block() for _ in range(depth))
            self.norm = nn.LayerNorm(D, eps=1e-6)

        def forward(self, img):
            x = self.patch_embed.proj(img).flatten(2).transpose(1, 2)
            x = torch.cat([self.cls_token.expand(x.shape[0], -1, -1), x], 1) + self.pos_embed
            taps = []
            for i, b in enumerate(self.blocks):
                x = b(x)
                if i in (2, 5, 8, 11):
                    taps.append(self.norm(x)[:, 1:])
            return torch.cat(taps, -1)

    return ViT()


def time_cuda(torch, fn, warmup, iters):
    for _ in range(warmup):
        fn()
    torch.cuda.synchronize()
    out = []
    for _ in range(iters):
        s, e = torch.cuda.Event(enable_timing=True), torch.cuda.Event(enable_timing=True)
        s.record()
        fn()
        e.record()
        e.synchronize()
        out.append(s.elapsed_time(e))
    return out


def write_json(path, doc):
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(doc, f, indent=1)
    os.replace(tmp, path)


def torch_setup(a):
    gh, gw = grid_for(a.width, a.height, a.label)
    plan = {"grid": [gh, gw], "tokens": 1 + gh * gw, "input": [3, gh * PATCH, gw * PATCH], "iters": a.iters}
    if a.dry_run:
        print(f"{a.verb} (dry run):", json.dumps(plan))
        return None
    import torch
    if not torch.cuda.is_available():
        sys.exit(f"gpu_peers.py {a.verb}: PyTorch sees no CUDA device")
    torch.backends.cuda.matmul.allow_tf32 = False
    dev = torch.device("cuda")
    res = {"device": torch.cuda.get_device_name(0), "torch": torch.__version__, **plan, "results": []}
    model = vit_s14(torch, (gh, gw)).to(dev).half().eval()
    img = torch.randn(1, 3, gh * PATCH, gw * PATCH, device=dev, dtype=torch.half)
    return torch, res, model, img


def run_torch(a):
    setup = torch_setup(a)
    if setup is None:
        return 0
    torch, res, model, img = setup
    with torch.inference_mode():
        res["results"].append({"what": "backbone fp16 SDPA eager", "batch": 1,
                               **summary(time_cuda(torch, lambda: model(img), a.warmup, a.iters))})
        write_json(a.out, res)
        static_in = img.clone()
        stream = torch.cuda.Stream()
        stream.wait_stream(torch.cuda.current_stream())
        with torch.cuda.stream(stream):
            for _ in range(3):
                model(static_in)
        torch.cuda.current_stream().wait_stream(stream)
        graph = torch.cuda.CUDAGraph()
        with torch.cuda.graph(graph):
            static_out = model(static_in)
        res["results"].append({"what": "backbone fp16 SDPA eager, CUDA graph replay", "batch": 1,
                               **summary(time_cuda(torch, graph.replay, a.warmup, a.iters))})
        del static_out
        write_json(a.out, res)
        feats = model(img)[0].reshape(-1, 4 * 384)[:, :384].contiguous()  # one tap's patch features
        protos = torch.randn(a.classes * a.prototypes, 384, device=img.device, dtype=torch.half)

        def head():
            d = torch.cdist(feats.float(), protos.float())
            return d.view(-1, a.classes, a.prototypes).amin(-1)

        res["results"].append({"what": "original head: torch.cdist fp32 + per-class min", "batch": 1,
                               **summary(time_cuda(torch, head, a.warmup, a.iters))})
    write_json(a.out, res)
    print(f"wrote {a.out}")
    return 0


def run_compile(a):
    setup = torch_setup(a)
    if setup is None:
        return 0
    torch, res, model, img = setup
    res["started"] = time.time()
    write_json(a.out, {**res, "compile": "started; a missing result means the timeout ended it"})
    with torch.inference_mode():
        t0 = time.time()
        comp = torch.compile(model, mode="max-autotune-no-cudagraphs")
        comp(img)
        res["compile_s"] = time.time() - t0
        res["results"].append({"what": "backbone fp16 SDPA torch.compile", "batch": 1, "compile_s": res["compile_s"],
                               **summary(time_cuda(torch, lambda: comp(img), a.warmup, a.iters))})
    write_json(a.out, res)
    print(f"wrote {a.out}")
    return 0


def write_frame(a):
    if a.dry_run:
        print(f"frame (dry run): would write a {a.width}x{a.height} PNG to {a.out}")
        return 0
    w, h = a.width, a.height
    rows = b"".join(b"\0" + bytes(v for x in range(w) for v in ((x * 7 + y * 3) % 256, (x * y) % 256, (255 - x // 8) % 256))
                    for y in range(h))
    chunk = lambda t, d: struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)
    with open(a.out, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)) +
                chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b""))
    print(f"wrote {a.out}")
    return 0


def read_npy(path):
    """A little-endian float32 .npy (what pixood writes) as a flat list or NumPy array."""
    with open(path, "rb") as f:
        data = f.read()
    if data[:6] != b"\x93NUMPY":
        raise ValueError(f"{path} is not a .npy file")
    hlen = struct.unpack("<H", data[8:10])[0] if data[6] == 1 else struct.unpack("<I", data[8:12])[0]
    start = (10 if data[6] == 1 else 12) + hlen
    header = data[start - hlen:start].decode("latin1")
    if "'<f4'" not in header:
        raise ValueError(f"{path}: expected float32 data, header {header.strip()}")
    try:
        import numpy
        return numpy.frombuffer(data[start:], dtype="<f4")
    except ImportError:
        n = (len(data) - start) // 4
        return list(struct.unpack(f"<{n}f", data[start:start + 4 * n]))


def average_precision(scores, positive):
    """AP of ranking by `scores` (descending) against boolean `positive`."""
    order = sorted(range(len(scores)), key=lambda i: -scores[i])
    hits, total, ap = 0, sum(1 for p in positive if p), 0.0
    for rank, i in enumerate(order, 1):
        if positive[i]:
            hits += 1
            ap += hits / rank
    return ap / total if total else 0.0


def run_compare(a):
    ref = read_npy(a.ref)
    lo, hi = float(min(ref)), float(max(ref))
    out = {"reference": a.ref, "pixels": len(ref), "maps": {}, "reference_range": [lo, hi],
           "note": ("the reference map is nearly constant (a random model's saturated scores): max |diff| holds, "
                    "the AP says little") if hi - lo < 0.05 else ""}
    try:
        import numpy as np
        ref = np.asarray(ref, dtype=np.float64)
        thr = np.quantile(ref, 0.9)
        pos = ref > thr
        for item in a.maps:
            name, path = item.split("=", 1)
            m = np.asarray(read_npy(path), dtype=np.float64)
            order = np.argsort(-m, kind="stable")
            hits = np.cumsum(pos[order])
            ap = float(np.sum(hits[pos[order]] / (np.nonzero(pos[order])[0] + 1)) / max(1, pos.sum()))
            out["maps"][name] = {"max_abs_diff": float(np.max(np.abs(m - ref))) if m.size == ref.size else None,
                                 "ap_top_decile": ap, "finite": bool(np.all(np.isfinite(m)))}
    except ImportError:
        s = sorted(ref)
        thr = s[int(0.9 * (len(s) - 1))]
        pos = [v > thr for v in ref]
        for item in a.maps:
            name, path = item.split("=", 1)
            m = read_npy(path)
            out["maps"][name] = {"max_abs_diff": max(abs(x - y) for x, y in zip(m, ref)) if len(m) == len(ref) else None,
                                 "ap_top_decile": average_precision(m, pos),
                                 "finite": all(math.isfinite(x) for x in m)}
    write_json(a.out, out)
    print(json.dumps(out["maps"]))
    return 0


def run_libs(a):
    dirs = set()
    try:
        import nvidia
        roots = list(getattr(nvidia, "__path__", []))
    except ImportError:
        roots = []
    for root in roots:
        for pattern in ("*/lib/libcublasLt.so*", "*/lib/libcudnn.so*", "cu*/lib/libcublasLt.so*", "cu*/lib/libcudnn.so*"):
            for f in glob.glob(os.path.join(root, pattern)):
                dirs.add(os.path.dirname(f))
    for d in sorted(dirs):
        print(d)
    return 0


def run_tests(a):
    import subprocess
    env = dict(os.environ, LD_LIBRARY_PATH=a.ld_path) if a.ld_path else None
    listed = subprocess.run([a.binary, "--gtest_list_tests", f"--gtest_filter={a.filter}"], capture_output=True,
                            text=True, check=True, env=env).stdout.splitlines()
    suites, suite = {}, None
    for line in listed:
        if not line.startswith(" ") and line.strip().endswith("."):
            suite = line.strip().rstrip(".")
            suites[suite] = []
        elif line.startswith(" ") and suite:
            suites[suite].append(line.split("#")[0].strip())
    os.makedirs(a.out, exist_ok=True)
    failed = 0
    for suite, tests in suites.items():
        safe = suite.replace("/", "_")
        names = ":".join(f"{suite}.{t}" for t in tests)
        with open(os.path.join(a.out, safe + ".log"), "w") as log:
            try:
                rc = subprocess.call([a.binary, f"--gtest_filter={names}", f"--gtest_output=json:{a.out}/{safe}.json"],
                                     stdout=log, stderr=subprocess.STDOUT, timeout=a.timeout, env=env)
            except subprocess.TimeoutExpired:
                rc = 124
        failed += rc != 0
        print(f"{suite}: {len(tests)} tests, exit {rc}")
    return 1 if failed else 0


def read_json(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError) as e:
        return {"missing": f"{os.path.basename(path)}: {e}"}


def gtest_counts(doc):
    if "missing" in doc:
        return doc
    out = {"tests": 0, "failures": 0, "skipped": 0, "failed": []}
    for suite in doc.get("testsuites", []):
        for t in suite.get("testsuite", []):
            out["tests"] += 1
            if t.get("failures"):
                out["failures"] += 1
                out["failed"].append(f"{suite['name']}.{t['name']}")
            elif t.get("result") == "SKIPPED" or t.get("status") == "NOTRUN":
                out["skipped"] += 1
    return out


def bench_summary(doc):
    if "missing" in doc:
        return doc
    stages = doc.get("stages", {})
    device = sum(v.get("mean_ms", 0) for v in stages.values() if isinstance(v, dict)) if stages else None
    return {"end_to_end": doc.get("end_to_end"), "whole_frame": doc.get("end_to_end_whole_frame"),
            "stages_mean_ms": {k: v.get("mean_ms") for k, v in stages.items() if isinstance(v, dict)},
            "graph": doc.get("graph"), "device_ms_sum_of_stages": device, "tokens": doc.get("settings", {}).get("tokens"),
            "emulated": doc.get("emulated")}


def ncu_top(path, n=15):
    """The `n` kernels with the most GPU time in an ncu --csv --print-summary per-kernel log."""
    if not os.path.exists(path):
        return {"missing": os.path.basename(path)}
    import csv
    rows = []
    with open(path, newline="", errors="replace") as f:
        lines = [l for l in f if l.startswith('"')]
    for r in csv.DictReader(lines):
        name, metric = r.get("Kernel Name") or r.get("Function Name"), r.get("Metric Name", "")
        if name and "duration" in metric:
            try:
                rows.append({"kernel": name[:120], "time": float(r.get("Metric Value", "0").replace(",", "")),
                             "unit": r.get("Metric Unit", "")})
            except ValueError:
                pass
    rows.sort(key=lambda r: -r["time"])
    return rows[:n]


def tail(path, n=1500):
    return open(path, errors="replace").read()[-n:] if os.path.exists(path) else "not run"


def run_report(a):
    out_dir = a.out or a.dir
    if a.dry_run:
        print(f"report (dry run): would read {a.dir} and write {out_dir}/device_check.json and .md")
        return 0
    d = a.dir
    gt = sorted(glob.glob(os.path.join(d, "gtest", "*.json")))
    rep = {"emulated": ("cuda-emu: the CUDA backend's kernels executed on the CPU; every time here is the "
                        "emulation's, not a GPU's") if a.emulated else None,
           "steps": read_json(os.path.join(d, "steps.json")),
           "tests": {os.path.basename(p)[:-5]: gtest_counts(read_json(p)) for p in gt},
           "correctness": {os.path.basename(p)[:-5]: read_json(p) for p in sorted(glob.glob(os.path.join(d, "compare_*.json")))},
           "pixood": {os.path.basename(p)[6:-5]: bench_summary(read_json(p)) for p in sorted(glob.glob(os.path.join(d, "bench_*.json")))},
           "ncu_top15": ncu_top(os.path.join(d, "ncu.csv")),
           "torch": read_json(os.path.join(d, "torch_peers.json")),
           "torch_compile": read_json(os.path.join(d, "torch_compile.json")),
           "memcheck": tail(os.path.join(d, "memcheck.log")), "racecheck": tail(os.path.join(d, "racecheck.log")),
           "bundle": tail(os.path.join(d, "bundle.txt"), 800)}
    os.makedirs(out_dir, exist_ok=True)
    write_json(os.path.join(out_dir, "device_check.json"), rep)
    md = ["# pixood device check", ""]
    if a.emulated:
        md += [f"**{rep['emulated']}.**", ""]
    gpu = tail(os.path.join(d, "gpu.csv"), 400).strip().replace("\n", "; ")
    md += [f"GPU: {gpu}", "", "## Steps", "", "| step | exit | seconds |", "|---|---|---|"]
    steps = rep["steps"] if isinstance(rep["steps"], list) else []
    md += [f"| {st.get('step')} | {st['rc'] if st.get('rc') is not None else 'skipped: ' + str(st.get('skipped'))} | "
           f"{st.get('seconds', '-')} |" for st in steps]
    md += ["", "## Tests (one process per suite)", "", "| suite | tests | failed | skipped |", "|---|---|---|---|"]
    for n, c in rep["tests"].items():
        md.append(f"| {n} | {c.get('tests', '-')} | {c.get('failures', c.get('missing', '-'))} | {c.get('skipped', '-')} |")
    md += ["", "## Full-size maps vs the CPU fp32 map", "", "| model | run | max abs diff | AP of CPU top decile |",
           "|---|---|---|---|"]
    for model, c in rep["correctness"].items():
        for run, v in c.get("maps", {}).items():
            md.append(f"| {model} | {run} | {v.get('max_abs_diff')} | {v.get('ap_top_decile')} |")
    md += ["", "## Timings (ms)" + (" — EMULATED, not GPU figures" if a.emulated else ""), "",
           "| system | mean | p50 | p99 | note |", "|---|---|---|---|---|"]
    for name, b in rep["pixood"].items():
        if "missing" in b:
            md.append(f"| pixood {name} | {b['missing']} | | | |")
            continue
        g = b.get("graph") or {}
        for key in ("end_to_end", "whole_frame"):
            st = b.get(key) or {}
            md.append(f"| pixood {name} {key} | {st.get('mean_ms')} | {st.get('p50_ms')} | {st.get('p99_ms')} | "
                      f"graph captured {g.get('plans_captured')}, replays {g.get('frames_replayed')}/{g.get('frames')} |")
        md.append(f"| pixood {name} device (sum of stage events) | {b.get('device_ms_sum_of_stages')} | | | "
                  f"{b.get('tokens')} tokens |")
    for doc in (rep["torch"], rep["torch_compile"]):
        for r in doc.get("results", []):
            md.append(f"| {r['what']} | {r.get('mean_ms')} | {r.get('p50_ms')} | {r.get('p99_ms')} | {doc.get('tokens')} tokens |")
        if "missing" in doc:
            md.append(f"| torch | {doc['missing']} | | | |")
    md += ["", "## ncu: top kernels of one frame", ""]
    top = rep["ncu_top15"]
    md += [f"- {k['kernel']}: {k['time']} {k['unit']}" for k in top] if isinstance(top, list) else [f"- {top}"]
    md += ["", "## compute-sanitizer (tails)", "", "```", rep["memcheck"][-700:], "", rep["racecheck"][-700:], "```", ""]
    with open(os.path.join(out_dir, "device_check.md"), "w") as f:
        f.write("\n".join(md))
    print(f"wrote {out_dir}/device_check.json and device_check.md")
    return 0


def main(argv=None):
    a = parse(argv)
    return {"torch": run_torch, "compile": run_compile, "frame": write_frame, "compare": run_compare,
            "libs": run_libs, "tests": run_tests, "report": run_report}[a.verb](a)


if __name__ == "__main__":
    sys.exit(main())
