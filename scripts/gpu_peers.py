#!/usr/bin/env python3
"""PyTorch peers of pixood's CUDA backend on the same GPU, and the device check's report.

  gpu_peers.py torch --out FILE.json [--label 640 --width 1280 --height 640] [--iters N] [--batches 1,2,4,...]
      The official-layout DINOv2 ViT-S/14 (patch_embed.proj, cls_token, pos_embed, blocks.i.{norm1, attn.qkv,
      attn.proj, ls1, norm2, mlp.fc1, mlp.fc2, ls2}, norm) in plain PyTorch with random weights, fp16, attention
      through torch.nn.functional.scaled_dot_product_attention: eager, then torch.compile if it compiles within
      --compile-budget seconds; a batch sweep (frames/s per B); and the original's head on the GPU (torch.cdist to
      every prototype, per-class minimum) as the baseline pipeline's head. Timed with CUDA events.
  gpu_peers.py frame --out FILE.png [--width 1280 --height 640]
      A deterministic street-free RGB test frame as PNG (standard library only): pixood bench's input.
  gpu_peers.py report --dir DIR
      Reads what scripts/device_check.sh left in DIR (gtest JSON, pixood bench JSON, torch JSON, sanitizer log) and
      writes DIR/device_check.json and DIR/device_check.md.

--dry-run (either verb) parses the arguments, prints what would run and imports nothing that needs a GPU.
"""
import argparse
import json
import os
import statistics
import sys
import time


def parse(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="verb", required=True)
    t = sub.add_parser("torch", help="time the PyTorch peers")
    t.add_argument("--out", required=True, help="JSON file to write")
    t.add_argument("--width", type=int, default=1280, help="input frame width (the issue's 2:1 frame)")
    t.add_argument("--height", type=int, default=640)
    t.add_argument("--label", type=int, default=640, help="resolution label: the short side after resizing")
    t.add_argument("--iters", type=int, default=200, help="timed iterations per configuration")
    t.add_argument("--warmup", type=int, default=20)
    t.add_argument("--batches", default="1,2,4,8,16,32", help="batch sweep (frames per forward)")
    t.add_argument("--compile", action="store_true", help="also time torch.compile (mode max-autotune-no-cudagraphs)")
    t.add_argument("--compile-budget", type=float, default=120.0, help="seconds torch.compile may take")
    t.add_argument("--classes", type=int, default=19)
    t.add_argument("--prototypes", type=int, default=1000, help="prototypes per class (the head baseline)")
    t.add_argument("--dry-run", action="store_true")
    fr = sub.add_parser("frame", help="write the test frame (PNG)")
    fr.add_argument("--out", required=True)
    fr.add_argument("--width", type=int, default=1280)
    fr.add_argument("--height", type=int, default=640)
    fr.add_argument("--dry-run", action="store_true")
    r = sub.add_parser("report", help="write device_check.json and .md from a device run's files")
    r.add_argument("--dir", required=True)
    r.add_argument("--dry-run", action="store_true")
    a = ap.parse_args(argv)
    if a.verb == "torch":
        a.batch_list = [int(b) for b in a.batches.split(",") if b]
        if not a.batch_list or min(a.batch_list) < 1:
            ap.error(f"--batches: '{a.batches}' is not a comma-separated list of positive integers")
        if a.iters < 1 or a.warmup < 0:
            ap.error("--iters must be >= 1 and --warmup >= 0")
    return a


def grid_for(width, height, label, patch=14):
    """pixood's DINOv2 sizing: the short side resized to the label, both sides floored to whole patches."""
    scale = label / min(width, height)
    w, h = round(width * scale), round(height * scale)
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
            self.patch_embed.proj = nn.Conv2d(3, D, 14, 14)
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


def run_torch(a):
    gh, gw = grid_for(a.width, a.height, a.label)
    plan = {"grid": [gh, gw], "input": [3, gh * 14, gw * 14], "batches": a.batch_list, "iters": a.iters,
            "compile": a.compile}
    if a.dry_run:
        print("torch peers (dry run):", json.dumps(plan))
        return 0
    import torch
    if not torch.cuda.is_available():
        sys.exit("gpu_peers.py torch: PyTorch sees no CUDA device")
    torch.backends.cuda.matmul.allow_tf32 = False
    dev = torch.device("cuda")
    res = {"device": torch.cuda.get_device_name(0), "torch": torch.__version__, **plan, "results": []}
    with torch.inference_mode():
        model = vit_s14(torch, (gh, gw)).to(dev).half().eval()
        img = torch.randn(1, 3, gh * 14, gw * 14, device=dev, dtype=torch.half)
        res["results"].append({"what": "backbone fp16 SDPA eager", "batch": 1,
                               **summary(time_cuda(torch, lambda: model(img), a.warmup, a.iters))})
        if a.compile:
            t0 = time.time()
            try:
                comp = torch.compile(model, mode="max-autotune-no-cudagraphs")
                comp(img)
                took = time.time() - t0
                if took <= a.compile_budget:
                    res["results"].append({"what": "backbone fp16 SDPA torch.compile", "batch": 1, "compile_s": took,
                                           **summary(time_cuda(torch, lambda: comp(img), a.warmup, a.iters))})
                else:
                    res["compile_skipped"] = f"compiled in {took:.0f} s, over the {a.compile_budget:.0f} s budget"
            except Exception as e:  # a failed compile is a result to report, not a crash of the check
                res["compile_skipped"] = f"torch.compile failed: {type(e).__name__}: {e}"[:500]
        for b in a.batch_list:
            try:
                x = img.expand(b, -1, -1, -1).contiguous()
                t = summary(time_cuda(torch, lambda: model(x), max(2, a.warmup // 4), max(5, a.iters // b)))
                t["frames_per_s"] = 1000.0 * b / t["mean_ms"]
                t["gpu_mem_mib"] = torch.cuda.max_memory_allocated() / 2**20
                res["results"].append({"what": "backbone fp16 SDPA eager, batch sweep", "batch": b, **t})
            except torch.cuda.OutOfMemoryError:
                res["results"].append({"what": "backbone fp16 SDPA eager, batch sweep", "batch": b, "error": "OOM"})
                break
        feats = model(img)[0].reshape(-1, 4 * 384)[:, :384].contiguous()  # one tap's patch features
        protos = torch.randn(a.classes * a.prototypes, 384, device=dev, dtype=torch.half)

        def head():
            d = torch.cdist(feats.float(), protos.float())
            return d.view(-1, a.classes, a.prototypes).amin(-1)

        res["results"].append({"what": "original head: torch.cdist fp32 + per-class min", "batch": 1,
                               **summary(time_cuda(torch, head, a.warmup, a.iters))})
    with open(a.out, "w") as f:
        json.dump(res, f, indent=1)
    print(f"wrote {a.out}")
    return 0


def write_frame(a):
    import struct
    import zlib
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


def read_json(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError) as e:
        return {"missing": f"{os.path.basename(path)}: {e}"}


def find_key(obj, key):
    """The first value stored under `key` anywhere in a JSON document (depth first), or None."""
    if isinstance(obj, dict):
        if key in obj:
            return obj[key]
        obj = list(obj.values())
    if isinstance(obj, list):
        for v in obj:
            found = find_key(v, key)
            if found is not None:
                return found
    return None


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


def run_report(a):
    if a.dry_run:
        print(f"report (dry run): would read {a.dir}/*.json and write device_check.json and device_check.md")
        return 0
    d = a.dir
    rep = {"steps": read_json(os.path.join(d, "steps.json")),
           "tests": {n: gtest_counts(read_json(os.path.join(d, f"gtest_{n}.json"))) for n in ("backend", "parity")},
           "pixood": {p: read_json(os.path.join(d, f"bench_cuda_{p}.json")) for p in ("fp16", "fp32")},
           "torch": read_json(os.path.join(d, "torch_peers.json"))}
    log = os.path.join(d, "memcheck.log")
    rep["memcheck"] = open(log).read()[-2000:] if os.path.exists(log) else "not run"
    with open(os.path.join(d, "device_check.json"), "w") as f:
        json.dump(rep, f, indent=1)
    csv = os.path.join(d, "gpu.csv")
    gpu = open(csv).read().strip().replace("\n", "; ") if os.path.exists(csv) else ""
    md = ["# pixood device check", "", f"GPU: {gpu or rep['torch'].get('device', 'unknown')}", "", "## Steps", "",
          "| step | exit | seconds |", "|---|---|---|"]
    steps = rep["steps"] if isinstance(rep["steps"], list) else []
    md += [f"| {st.get('step')} | {st.get('rc', st.get('skipped'))} | {st.get('seconds', '-')} |" for st in steps]
    md += ["", "## Tests", "",
          "| binary | tests | failed | skipped |", "|---|---|---|---|"]
    for n, c in rep["tests"].items():
        md.append(f"| {n} | {c.get('tests', '-')} | {c.get('failures', c.get('missing', '-'))} | {c.get('skipped', '-')} |")
    md += ["", "## Timings (ms, CUDA events)", "", "| system | batch | mean | p50 | p99 | max | frames/s |",
           "|---|---|---|---|---|---|---|"]
    for p, r in rep["pixood"].items():
        for key in ("end_to_end", "end_to_end_whole_frame"):
            st = find_key(r, key)
            if st is None:
                md.append(f"| pixood cuda {p} {key} | 1 | {r.get('missing', 'no such figure in the JSON')} | | | | |")
                continue
            md.append(f"| pixood cuda {p} {key} | 1 | {st.get('mean_ms', 0):.3f} | {st.get('p50_ms', 0):.3f} | "
                      f"{st.get('p99_ms', 0):.3f} | {st.get('max_ms', 0):.3f} | {st.get('fps', 0):.1f} |")
        bb = (find_key(r, "stages") or {}).get("backbone")
        if bb:
            md.append(f"| pixood cuda {p} backbone stage | 1 | {bb.get('mean_ms', 0):.3f} | {bb.get('p50_ms', 0):.3f} | "
                      f"{bb.get('p99_ms', 0):.3f} | {bb.get('max_ms', 0):.3f} | |")
    for r in rep["torch"].get("results", []):
        f = lambda k: f"{r[k]:.3f}" if isinstance(r.get(k), float) else str(r.get(k, ""))
        md.append(f"| {r['what']} | {r['batch']} | {f('mean_ms')} | {f('p50_ms')} | {f('p99_ms')} | {f('max_ms')} | "
                  f"{f('frames_per_s')} |")
    md += ["", "## compute-sanitizer memcheck (tail)", "", "```", rep["memcheck"][-1500:], "```", ""]
    with open(os.path.join(d, "device_check.md"), "w") as f:
        f.write("\n".join(md))
    print(f"wrote {d}/device_check.json and {d}/device_check.md")
    return 0


def main(argv=None):
    a = parse(argv)
    return {"torch": run_torch, "frame": write_frame, "report": run_report}[a.verb](a)


if __name__ == "__main__":
    sys.exit(main())
