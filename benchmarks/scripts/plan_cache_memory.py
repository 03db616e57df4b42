#!/usr/bin/env python3
"""Memory of `pixood detect` over many input sizes against one size: the plan cache's bound, measured.

Writes a 12-block random ViT-S/14 at label 560 (`pixood random-model`), 40 noise PNGs of 40 sizes and 40 of one
size, runs `pixood detect --threads 2` on each folder and prints the peak resident memory of each run (the kernel's
ru_maxrss, and the peak of the anonymous memory sampled every 5 ms: the weights' file pages excluded) and their
ratio. Standard library only.

  python3 benchmarks/scripts/plan_cache_memory.py --pixood build/pixood [--work DIR] [--frames 40] [-- EXTRA DETECT OPTIONS]
"""
import argparse
import os
import random
import shutil
import struct
import subprocess
import sys
import tempfile
import time
import zlib


def write_png(path, width, height, rng):
    raw = b"".join(b"\0" + rng.randbytes(3 * width) for _ in range(height))

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)) +
                chunk(b"IDAT", zlib.compress(raw, 1)) + chunk(b"IEND", b""))


def many_sizes(n):
    """n distinct sizes from 400×300 to about 2048×1100, widths and aspect ratios both varying."""
    return [(400 + (1648 * i) // max(n - 1, 1), 300 + (i * 37) % 800) for i in range(n)]


def status_kb(pid, key):
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1])
    except OSError:
        pass
    return 0


def run(cmd):
    """Runs cmd; returns (peak RSS MiB from ru_maxrss, peak anonymous RSS MiB sampled, seconds)."""
    t0 = time.monotonic()
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    anon = 0
    while True:
        pid, status, usage = os.wait4(p.pid, os.WNOHANG)
        if pid:
            break
        anon = max(anon, status_kb(p.pid, "RssAnon"))
        time.sleep(0.005)
    if os.waitstatus_to_exitcode(status) != 0:
        sys.exit(f"failed: {' '.join(cmd)}\n{p.stderr.read().decode()}")
    return usage.ru_maxrss / 1024, anon / 1024, time.monotonic() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pixood", required=True)
    ap.add_argument("--work", help="folder for the model and images (default: a temporary one, removed)")
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--one-size", default="1280x720")
    ap.add_argument("extra", nargs="*", help="options added to pixood detect")
    a = ap.parse_args()
    work = a.work or tempfile.mkdtemp(prefix="pixood-plan-memory-")
    os.makedirs(work, exist_ok=True)
    model = os.path.join(work, "vits14-560.pixood")
    if not os.path.exists(model):
        subprocess.run([a.pixood, "random-model", "--arch", "dinov2_vits14", "--size", "560", "--out", model],
                       check=True, stdout=subprocess.DEVNULL)
    w1, h1 = map(int, a.one_size.split("x"))
    rng = random.Random(0)
    folders = {"one size": [(w1, h1)] * a.frames, f"{a.frames} sizes": many_sizes(a.frames)}
    results = {}
    for label, sizes in folders.items():
        d = os.path.join(work, label.replace(" ", "-"))
        if not os.path.isdir(d) or len(os.listdir(d)) != len(sizes):
            shutil.rmtree(d, ignore_errors=True)
            os.makedirs(d)
            for i, (w, h) in enumerate(sizes):
                write_png(os.path.join(d, f"f{i:02d}.png"), w, h, rng)
        out = os.path.join(work, "out")
        shutil.rmtree(out, ignore_errors=True)
        results[label] = run([a.pixood, "detect", "--model", model, "--input", d, "--output", out, "--threads", "2",
                              *a.extra])
        print(f"{label}: peak RSS {results[label][0]:.0f} MiB, peak anonymous {results[label][1]:.0f} MiB, "
              f"{results[label][2]:.0f} s", flush=True)
    one, many = results["one size"], results[f"{a.frames} sizes"]
    print(f"ratio {a.frames} sizes / one size: peak RSS {many[0] / one[0]:.2f}, peak anonymous {many[1] / one[1]:.2f}"
          f" (load {os.getloadavg()[0]:.1f})")
    if not a.work:
        shutil.rmtree(work)


if __name__ == "__main__":
    main()
