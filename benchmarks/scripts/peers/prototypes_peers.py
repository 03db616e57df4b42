#!/usr/bin/env python3
"""Peer benchmark: the prototype stage (per-class nearest-prototype squared distance), PyTorch vs pixood.

PyTorch (PyPI torch, CPU): for each class, torch.cdist(e, mu_c) then .min(dim=1) and squared, as the original
computes it; also one fused matmul variant (||e||^2 + min_k(||mu||^2 - 2 e.mu)) over all classes at once.
pixood: build/benchmarks/bench_kernels --benchmark_filter=prototypes (its fp32 and bf16 fused kernels) and the
oneDNN GEMM of the same shape (the stage's GEMM alone, without the min). Same shape everywhere: 990 patches,
C=19 classes, K=1000 prototypes, D=384 (14.4 GFLOP), same thread count. Timing is round robin so that other
load on a shared machine falls on every system alike; medians are printed as a Markdown table.

Usage:
    python benchmarks/scripts/peers/prototypes_peers.py --bench build/benchmarks/bench_kernels [--threads 2] [--rounds 5]
"""

import argparse
import json
import os
import statistics
import subprocess


def parse():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bench", default="build/benchmarks/bench_kernels")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--iters", type=int, default=5, help="timed calls per system per round")
    ap.add_argument("--patches", type=int, default=990)
    return ap.parse_args()


ARGS = parse()
os.environ["OMP_NUM_THREADS"] = str(ARGS.threads)

import torch  # noqa: E402

from peer_common import timings_ms  # noqa: E402

C, K, D = 19, 1000, 384
GFLOP = 2e-9 * ARGS.patches * C * K * D


def torch_cdist(e, protos):
    return torch.stack([torch.cdist(e, p).min(dim=1).values.square() for p in protos], dim=1)


def torch_matmul(e, cat, norms):
    d = norms[None, :] - 2.0 * (e @ cat.T)
    return (d.view(e.shape[0], C, K).min(dim=2).values + (e * e).sum(1, keepdim=True)).clamp_min(0)


def time_pixood(iters):
    flt = "prototypes/cpu_fp32/990|prototypes/cpu_bf16/990|linear/fp32_prototype_gemm"
    cmd = [ARGS.bench, f"--benchmark_filter={flt}", f"--benchmark_repetitions={iters}", "--benchmark_format=json",
           "--benchmark_min_time=0.2"]
    env = dict(os.environ, OMP_NUM_THREADS=str(ARGS.threads))
    res = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True, env=env).stdout)
    out = {}
    for b in res["benchmarks"]:
        if b.get("run_type") != "iteration":
            continue
        name = b["run_name"].split("/")[1]
        out.setdefault(name, []).append(b["real_time"])  # ms (the benchmark's unit)
    return out


def main():
    torch.set_num_threads(ARGS.threads)
    g = torch.Generator().manual_seed(0)
    e = torch.randn(ARGS.patches, D, generator=g)
    protos = [torch.randn(K, D, generator=g) for _ in range(C)]
    cat = torch.cat(protos)
    norms = (cat * cat).sum(1)
    ref = torch_cdist(e.double(), [p.double() for p in protos])
    dev = (torch_matmul(e, cat, norms).double() - ref).abs().max().item() / ref.abs().max().item()
    times = {"torch cdist + min (per class)": [], "torch matmul + min (fused graph)": []}
    for r in range(ARGS.rounds):
        times["torch cdist + min (per class)"] += timings_ms(lambda: torch_cdist(e, protos), 1, ARGS.iters)
        times["torch matmul + min (fused graph)"] += timings_ms(lambda: torch_matmul(e, cat, norms), 1, ARGS.iters)
        for k, v in time_pixood(ARGS.iters).items():
            times.setdefault(k, []).extend(v)
        print(f"round {r + 1}/{ARGS.rounds} done", flush=True)
    labels = {"cpu_fp32": "pixood fused fp32", "cpu_bf16": "pixood fused bf16 (fp32 accumulation)",
              "fp32_prototype_gemm": "pixood's oneDNN sgemm alone (no min)"}
    base = statistics.median(times["torch cdist + min (per class)"])
    print(f"\n{ARGS.patches} patches x {C} classes x {K} prototypes x D {D} = {GFLOP:.1f} GFLOP, "
          f"{ARGS.threads} threads, torch {torch.__version__}, {ARGS.rounds} rounds x {ARGS.iters}; "
          f"torch matmul vs float64 cdist: rel dev {dev:.1e}; "
          f"load average {os.getloadavg()[0]:.2f}\n")
    print("| system | median ms | GFLOP/s | ratio to torch cdist |")
    print("|---|---:|---:|---:|")
    for k, v in times.items():
        m = statistics.median(v)
        print(f"| {labels.get(k, k)} | {m:.1f} | {GFLOP / m * 1e3:.0f} | {m / base:.2f} |")


if __name__ == "__main__":
    main()
