#!/usr/bin/env python3
"""Thread scaling of pixood's whole frame: 1 vs 2 threads (--threads), on an idle machine and under a background
load of busy processes, round robin. The criterion (docs/threads.md): 2 threads never slower than 1, and at least
1.8x faster than 1 when the machine is idle.

Model: `pixood random-model` (DINOv2 ViT-S/14, 19 classes x 1000 prototypes; the sizes of --arch/--classes/
--prototypes/--size). Each cell is one `pixood bench --json` run (--iters timed frames after --warmup) of the
generated 2048x1024 frame at label --size; its p50 of the inference (end to end) and of the whole frame (decode
included) are kept. Conditions (--conditions): "idle" (nothing started by the script) and "loadN" (N busy
processes, `while True: pass`, for the duration of the condition). In a condition, --rounds rounds each run every
(wait policy, precision, thread count) once, taking turns; a figure is the median of its rounds' p50s. The 1-minute
load average before and after each condition is recorded.

Wait policies (--policies): "cli" runs the CLI as it is (it chooses OMP_WAIT_POLICY=PASSIVE for itself unless the
environment sets one); "active" sets OMP_WAIT_POLICY=ACTIVE (spinning OpenMP threads), which pixood's own pool
should not care about: its workers sleep whatever the policy.

--fifo runs every pixood under SCHED_FIFO (`chrt -f 10`, needs root or CAP_SYS_NICE), under a watchdog at a higher
priority: on a machine that other users' processes share, they then get a core only while pixood's threads sleep,
which stands in for an idle machine (condition idle only).

Needs only Python 3 and a built pixood. Usage:
  python3 benchmarks/scripts/thread_scaling.py --pixood build/pixood [--pixood old=OTHER/pixood] --out /tmp/threads [--conditions idle,load2]
      [--precisions fp32,int8] [--policies cli,active] [--rounds 3] [--iters 10] [--warmup 3] [--size 640]
      [--fifo]
  --pixood NAME=PATH more than once times several builds side by side (before/after), taking turns in each round.
  --smoke: a tiny model and one short round (the CTest check that the script works; its times mean nothing).
Writes OUT/thread_scaling.md (the tables) and OUT/thread_scaling.json (every cell).
"""
import argparse
import json
import os
import platform
import shlex
import statistics
import subprocess
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "peers"))
from background_load import background_load, check_condition, load1  # noqa: E402


def make_model(pixood, path, args):
    cmd = [pixood, "random-model", "--arch", args.arch, "--classes", str(args.classes), "--prototypes",
           str(args.prototypes), "--size", str(args.size), "--out", path]
    if args.depth:
        cmd += ["--depth", str(args.depth)]
    subprocess.run(cmd, check=True, capture_output=True)


FIFO_WATCHDOG_S = 900


def fifo_command(cmd):
    """cmd under SCHED_FIFO priority 10, killed after FIFO_WATCHDOG_S by a `timeout` at priority 20 (a runaway
    real-time process would otherwise hold the cores)."""
    return ["chrt", "-f", "20", "timeout", str(FIFO_WATCHDOG_S), "chrt", "-f", "10"] + cmd


def check_fifo(conditions, prog):
    if any(c != "idle" for c in conditions):
        sys.exit(f"{prog}: --fifo runs only the condition idle (busy processes at the same real-time priority "
                 f"would hold a core until they end), not '{','.join(conditions)}'")
    r = subprocess.run(["chrt", "-f", "10", "true"], capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"{prog}: --fifo needs `chrt -f` (util-linux) and the right to use SCHED_FIFO (root or "
                 f"CAP_SYS_NICE): {r.stderr.strip() or 'chrt failed'}")


def bench_cell(pixood, model, out_dir, args, policy, precision, threads, tag):
    out = os.path.join(out_dir, f"cell_{tag}.json")
    cmd = [pixood, "bench", "--model", model, "--size", str(args.size), "--iters", str(args.iters), "--warmup",
           str(args.warmup), "--threads", str(threads), "--precision", precision, "--energy", "none", "--json", out]
    env = dict(os.environ)
    env.pop("OMP_WAIT_POLICY", None)
    env.pop("GOMP_SPINCOUNT", None)
    if policy == "active":
        env["OMP_WAIT_POLICY"] = "ACTIVE"
    elif policy == "passive":
        env["OMP_WAIT_POLICY"] = "PASSIVE"
    elif policy != "cli":
        sys.exit(f"thread_scaling.py: unknown policy '{policy}' (cli, active or passive)")
    if args.fifo:
        cmd = fifo_command(cmd)
    r = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"thread_scaling.py: {shlex.join(cmd)} failed ({r.returncode}):\n{r.stderr}")
    with open(out) as f:
        j = json.load(f)
    return j["end_to_end"]["p50_ms"], j["end_to_end_whole_frame"]["p50_ms"], shlex.join(cmd)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pixood", required=True, action="append",
                    help="the pixood CLI (build/pixood), or NAME=PATH; repeat to compare builds")
    ap.add_argument("--out", required=True, help="folder for the model, the cells and the report")
    ap.add_argument("--conditions", default="idle,load2", help="idle and/or loadN (N busy processes)")
    ap.add_argument("--precisions", default="fp32,int8")
    ap.add_argument("--policies", default="cli", help="cli (the CLI's own choice), active and/or passive")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--iters", type=int, default=10)
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--size", type=int, default=640, help="resolution label")
    ap.add_argument("--arch", default="dinov2_vits14")
    ap.add_argument("--depth", type=int, default=0, help="backbone blocks (0: the architecture's)")
    ap.add_argument("--classes", type=int, default=19)
    ap.add_argument("--prototypes", type=int, default=1000)
    ap.add_argument("--fifo", action="store_true",
                    help="run each pixood under SCHED_FIFO (root): the stand-in for an idle machine on a shared one")
    ap.add_argument("--smoke", action="store_true", help="tiny model, one short round: checks the script runs")
    args = ap.parse_args()
    if args.fifo:
        check_fifo(args.conditions.split(","), "thread_scaling.py")
    if args.smoke:
        args.depth, args.classes, args.prototypes, args.size = 2, 3, 8, 112
        args.rounds, args.iters, args.warmup = 1, 1, 0
    os.makedirs(args.out, exist_ok=True)
    model = os.path.join(args.out, "model.pixood")
    systems = []
    for spec in args.pixood:
        name, _, path = spec.rpartition("=")
        systems.append((name or os.path.basename(os.path.dirname(os.path.abspath(path))) or "pixood", path))
    if len({n for n, _ in systems}) != len(systems):
        sys.exit("thread_scaling.py: give each --pixood a distinct NAME=PATH")
    make_model(systems[0][1], model, args)
    threads = [int(t) for t in args.threads.split(",")]
    precisions = args.precisions.split(",")
    policies = args.policies.split(",")
    res = {"machine": {"cpus": os.cpu_count(), "platform": platform.platform(), "started": time.strftime(
        "%Y-%m-%d %H:%M:%S UTC", time.gmtime())}, "args": vars(args), "cells": [], "conditions": []}
    for condition in args.conditions.split(","):
        check_condition(condition, "thread_scaling.py")
        with background_load(condition):
            cond = {"condition": condition, "load_before": load1()}
            for rnd in range(args.rounds):
                for policy in policies:
                    for precision in precisions:
                        for t in threads:
                            for name, exe in systems:
                                tag = f"{condition}_{name}_{policy}_{precision}_{t}_{rnd}"
                                inf, whole, cmd = bench_cell(exe, model, args.out, args, policy, precision, t, tag)
                                res["cells"].append({"condition": condition, "system": name, "policy": policy,
                                                     "precision": precision, "threads": t, "round": rnd,
                                                     "inference_p50_ms": inf, "whole_frame_p50_ms": whole,
                                                     "load": load1(), "command": cmd})
                                print(f"{tag}: inference {inf:.1f} ms, whole frame {whole:.1f} ms, "
                                      f"load {load1():.1f}", flush=True)
            cond["load_after"] = load1()
        res["conditions"].append(cond)
    with open(os.path.join(args.out, "thread_scaling.json"), "w") as f:
        json.dump(res, f, indent=1)
    report = render(res, [n for n, _ in systems], threads, precisions, policies)
    with open(os.path.join(args.out, "thread_scaling.md"), "w") as f:
        f.write(report)
    print(report)


def render(res, systems, threads, precisions, policies):
    def med(cond, sysname, pol, prec, t, key):
        v = [c[key] for c in res["cells"] if (c["condition"], c["system"], c["policy"], c["precision"],
                                              c["threads"]) == (cond, sysname, pol, prec, t)]
        return statistics.median(v) if v else None

    a = res["args"]
    head = ["condition", "load before → after", "build", "wait policy", "precision"]
    head += [f"{t} thr. inference / whole frame (ms)" for t in threads]
    if 1 in threads and 2 in threads:
        head += ["speed-up 2 vs 1 thread (inference)", "criterion"]
    lines = [f"pixood whole frame, {a['arch']} random model ({a['classes']} classes x {a['prototypes']} prototypes), "
             f"label {a['size']}, medians of {a['rounds']} rounds of `pixood bench --iters {a['iters']}` p50s; "
             f"{res['machine']['cpus']} CPUs, started {res['machine']['started']}"
             + ("; every pixood under SCHED_FIFO (--fifo)" if a.get("fifo") else ""), "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for cond in res["conditions"]:
        c = cond["condition"]
        for sysname in systems:
            for pol in policies:
                for prec in precisions:
                    row = [c, f"{cond['load_before']:.1f} → {cond['load_after']:.1f}", sysname, pol, prec]
                    for t in threads:
                        i = med(c, sysname, pol, prec, t, "inference_p50_ms")
                        w = med(c, sysname, pol, prec, t, "whole_frame_p50_ms")
                        row.append(f"{i:.1f} / {w:.1f}")
                    if 1 in threads and 2 in threads:
                        s = med(c, sysname, pol, prec, 1, "inference_p50_ms") / med(c, sysname, pol, prec, 2,
                                                                                     "inference_p50_ms")
                        need = 1.8 if c == "idle" else 1.0
                        row += [f"{s:.2f}", f"≥ {need}: {'met' if s >= need else 'missed'}"]
                    lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
