#!/usr/bin/env python3
"""`python -m pixood.ray detect` throughput with 1 and 2 workers on this machine (docs/BENCHMARKS.md, "Ray").

A random-weight model (`pixood random-model`, 19 classes x 1000 prototypes, --depth blocks), a folder of --frames
synthetic 1024x512 frames (`pixood synth`). Per round, in turn: `pixood detect` in one process with 1 and 2
threads (the peers: what one node does without Ray), then the Ray runner with 1 and 2 workers of one thread each
on a local Ray started by the runner (Ray's start-up and shut-down included: the runner's wall time, as a user
sees it). The output folder is removed before each run, so every frame is computed. Medians over --rounds; frames/s = frames / wall seconds.

usage: PYTHONPATH=build/python .venv/bin/python benchmarks/scripts/ray_throughput.py --pixood build/pixood [--rounds 3]
"""
import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time


def timed(cmd, env):
    t0 = time.perf_counter()
    r = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pixood", default="build/pixood")
    ap.add_argument("--frames", type=int, default=24)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--size", type=int, default=448, help="Resolution label")
    ap.add_argument("--depth", type=int, default=12, help="ViT blocks of the random model (12 = ViT-S)")
    ap.add_argument("--batch", type=int, default=2, help="Frames per Ray task")
    args = ap.parse_args()
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0", RAY_AUTH_MODE="disabled", OMP_NUM_THREADS="1")
    with tempfile.TemporaryDirectory() as tmp:
        model = os.path.join(tmp, "m.pixood")
        subprocess.run([args.pixood, "random-model", "--depth", str(args.depth), "--size", str(args.size), "--out",
                        model], check=True, capture_output=True)
        subprocess.run([args.pixood, "synth", "--out", os.path.join(tmp, "synth"), "--frames", str(args.frames),
                        "--width", "1024", "--height", "512"], check=True, capture_output=True)
        images = os.path.join(tmp, "synth", "leftImg8bit", "train")
        out = os.path.join(tmp, "out")
        runs = {
            "pixood detect, 1 thread": [args.pixood, "detect", "--model", model, "--input", images, "--output", out,
                                        "--threads", "1"],
            "pixood detect, 2 threads": [args.pixood, "detect", "--model", model, "--input", images, "--output", out,
                                         "--threads", "2"],
        }
        for w in (1, 2):
            runs[f"pixood.ray detect, {w} worker(s)"] = [
                sys.executable, "-m", "pixood.ray", "detect", "--model", model, "--input", images, "--output", out,
                "--workers", str(w), "--threads", "1", "--batch", str(args.batch)]
        seconds = {k: [] for k in runs}
        for r in range(args.rounds):
            for name, cmd in runs.items():
                shutil.rmtree(out, ignore_errors=True)
                seconds[name].append(timed(cmd, env))
                print(f"round {r + 1} {name}: {seconds[name][-1]:.1f} s", file=sys.stderr)
        base = statistics.median(seconds["pixood.ray detect, 1 worker(s)"])
        print(f"{args.frames} frames of 1024x512, label {args.size}, depth {args.depth}, {args.rounds} rounds "
              f"(medians)")
        print("| run | wall s | frames/s | vs Ray 1 worker |")
        print("|---|---|---|---|")
        for name, s in seconds.items():
            m = statistics.median(s)
            print(f"| {name} | {m:.1f} | {args.frames / m:.2f} | {base / m:.2f}x |")


if __name__ == "__main__":
    main()
