#!/usr/bin/env python3
"""Where pixood's frame goes at 1 and 2 threads: the thread pool's own profile (PIXOOD_POOL_PROFILE, docs/threads.md)
of `pixood bench`, turned into the Amdahl bound and the losses behind a 2-thread speed-up.

Each (precision, thread count) cell runs `pixood bench` twice, with --warmup 1 and --iters 2 and 2 + --iters; the
difference of the two runs' profiles divided by --iters is one frame's: per region call site the caller's CPU time,
the helpers' chunk time, the regions' wall time, the caller's end wait and the helpers' join latency, and each
thread's CPU and run-queue wait (/proc schedstat). --rounds rounds take turns over the cells; figures are medians.

Per precision: T1 = preprocess + inference (bench means, decode excluded) at 1 thread; R1 = its regions' wall time;
serial s = T1 - R1; Amdahl bound = T1 / (s + R1 / 2); CPU inflation = regions' CPU at 2 threads (caller + helpers)
over R1's CPU; predicted 2-thread time = s + inflated region CPU / 2; the rest of the measured T2 is the regions'
hand-out (helpers joining late, the end wait).

--fifo runs each pixood under SCHED_FIFO (as benchmarks/scripts/thread_scaling.py --fifo): the stand-in for an idle
machine on a shared one. Needs Python 3, a built pixood and addr2line (binutils). Usage:
  python3 benchmarks/scripts/thread_profile.py --pixood build/pixood --out /tmp/threads-profile [--fifo] [--precisions fp32,int8]
      [--rounds 3] [--iters 10] [--size 640] [--smoke]
Writes OUT/thread_profile.md and OUT/thread_profile.json.
"""
import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from thread_scaling import check_fifo, fifo_command, make_model  # noqa: E402

PRE = 2  # the shorter run's timed iterations


def bench(args, model, precision, threads, iters):
    out = os.path.join(args.out, "cell.json")
    cmd = [args.pixood, "bench", "--model", model, "--size", str(args.size), "--iters", str(iters), "--warmup", "1",
           "--threads", str(threads), "--precision", precision, "--energy", "none", "--json", out]
    if args.fifo:
        cmd = fifo_command(cmd)
    r = subprocess.run(cmd, env=dict(os.environ, PIXOOD_POOL_PROFILE="1"), capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"thread_profile.py: {' '.join(cmd)} failed ({r.returncode}):\n{r.stderr}")
    with open(out) as f:
        j = json.load(f)
    prof = {"sites": {}, "tasks": {}, "thread_cpu_ns": 0}
    for line in r.stderr.splitlines():
        w = line.split()
        if len(w) < 3 or w[0] != "pool-profile":
            continue
        if w[1] == "thread_cpu_ns":
            prof["thread_cpu_ns"] = int(w[2])
        elif w[1] == "task":
            prof["tasks"][w[2]] = {"run_ns": int(w[4]), "wait_ns": int(w[6])}
        elif w[1] == "site":
            prof["sites"][w[2]] = dict(zip(w[3::2], map(int, w[4::2])))
    if not prof["sites"]:
        sys.exit("thread_profile.py: no pool-profile lines on stderr: a pixood without the pool's profile?")
    stages = {k: {"p50": v["p50_ms"], "mean": v["mean_ms"]} for k, v in j["stages"].items()}
    return prof, stages, j["end_to_end"]


NAMES = {}


def site_name(site):
    if site not in NAMES:
        lib, _, off = site.rpartition("+")
        r = subprocess.run(["addr2line", "-f", "-C", "-e", lib, off], capture_output=True, text=True)
        n = r.stdout.split("\n")[0] if r.returncode == 0 else site
        for junk in ("(anonymous namespace)::", "N_AVX3::", "N_AVX2::", "N_SSE4::", "N_AVX3_ZEN4::"):
            n = n.replace(junk, "")
        n = re.sub(r"^(pixood::parallel_(for|blocks)<)+", "", n)
        NAMES[site] = re.split(r"[(<]", n, maxsplit=1)[0].replace("pixood::", "") or site
    return NAMES[site]


def per_frame(a, b, iters):
    sites = {}
    for site, v in b["sites"].items():
        u = a["sites"].get(site, {})
        name = site_name(site)
        d = sites.setdefault(name, {})
        for k, x in v.items():
            d[k] = d.get(k, 0) + (x - u.get(k, 0)) / iters / (1e6 if k.endswith("_ns") else 1)
    main = min(b["tasks"], key=int) if b["tasks"] else None  # the process's first thread
    run = {"main": 0.0, "other": 0.0}
    wait = {"main": 0.0, "other": 0.0}
    for t, v in b["tasks"].items():
        u = a["tasks"].get(t, {"run_ns": 0, "wait_ns": 0})
        key = "main" if t == main else "other"
        run[key] += (v["run_ns"] - u["run_ns"]) / iters / 1e6
        wait[key] += (v["wait_ns"] - u["wait_ns"]) / iters / 1e6
    return {"sites": sites, "run_ms": run, "runqueue_wait_ms": wait}


def rerender(path):
    """Writes the report again from a run's thread_profile.json (--render)."""
    with open(path) as f:
        return render(json.load(f))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pixood", required=True, help="the pixood CLI (build/pixood)")
    ap.add_argument("--out", required=True, help="folder for the model and the report")
    ap.add_argument("--precisions", default="fp32,int8")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--iters", type=int, default=10, help="frames in the difference of the two runs")
    ap.add_argument("--size", type=int, default=640)
    ap.add_argument("--arch", default="dinov2_vits14")
    ap.add_argument("--depth", type=int, default=0)
    ap.add_argument("--classes", type=int, default=19)
    ap.add_argument("--prototypes", type=int, default=1000)
    ap.add_argument("--fifo", action="store_true", help="each pixood under SCHED_FIFO (root)")
    ap.add_argument("--smoke", action="store_true", help="tiny model, one short round: checks the script runs")
    ap.add_argument("--render", metavar="JSON", help="only write the report of an earlier run's thread_profile.json")
    args = ap.parse_args()
    if args.render:
        report = rerender(args.render)
        with open(os.path.join(args.out, "thread_profile.md"), "w") as f:
            f.write(report)
        print(report)
        return
    if args.smoke:
        args.depth, args.classes, args.prototypes, args.size, args.rounds, args.iters = 2, 3, 8, 112, 1, 1
    if args.fifo:
        check_fifo(["idle"], "thread_profile.py")
    os.makedirs(args.out, exist_ok=True)
    model = os.path.join(args.out, "model.pixood")
    make_model(args.pixood, model, args)
    cells = []
    for rnd in range(args.rounds):
        for precision in args.precisions.split(","):
            for threads in (1, 2):
                a, _, _ = bench(args, model, precision, threads, PRE)
                b, stages, e2e = bench(args, model, precision, threads, PRE + args.iters)
                c = per_frame(a, b, args.iters)
                c.update(round=rnd, precision=precision, threads=threads, inference_p50_ms=e2e["p50_ms"],
                         inference_mean_ms=e2e["mean_ms"], preprocess_mean_ms=stages["preprocess"]["mean"],
                         stages_ms=stages, load=os.getloadavg()[0])
                cells.append(c)
                print(f"round {rnd} {precision} {threads} thread(s): inference p50 {e2e['p50_ms']:.1f} ms, load "
                      f"{c['load']:.1f}",
                      flush=True)
    res = {"args": vars(args), "started": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()), "cells": cells}
    with open(os.path.join(args.out, "thread_profile.json"), "w") as f:
        json.dump(res, f, indent=1)
    report = render(res)
    with open(os.path.join(args.out, "thread_profile.md"), "w") as f:
        f.write(report)
    print(report)


def render(res):
    med = statistics.median
    a = res["args"]
    out = [f"pool profile of `pixood bench` ({a['arch']}, label {a['size']}), one frame = difference of "
           f"--iters {PRE} and {PRE + a['iters']} runs, medians of {a['rounds']} rounds"
           + ("; under SCHED_FIFO (--fifo)" if a["fifo"] else ""), ""]
    for prec in a["precisions"].split(","):
        cs = {t: [c for c in res["cells"] if c["precision"] == prec and c["threads"] == t] for t in (1, 2)}

        def m(t, f):
            return med([f(c) for c in cs[t]])

        def total(c, key):
            return sum(s.get(key, 0) for s in c["sites"].values())

        t1 = m(1, lambda c: c["inference_mean_ms"] + c["preprocess_mean_ms"])
        t2 = m(2, lambda c: c["inference_mean_ms"] + c["preprocess_mean_ms"])
        r1 = m(1, lambda c: total(c, "wall_ns"))
        cpu1 = m(1, lambda c: total(c, "caller_cpu_ns"))
        cpu2 = m(2, lambda c: total(c, "caller_cpu_ns") + total(c, "helper_ns"))
        serial = t1 - r1  # slightly negative within the noise when almost nothing is serial
        if serial < -0.05 * t1 or cpu1 <= 0 or t2 <= 0:
            out += [f"**{prec}**: the profile does not add up (serial {serial:.1f} ms, regions' CPU {cpu1:.1f} ms): "
                    "too few frames or too much noise (raise --iters)", ""]
            continue
        bound = t1 / (max(serial, 0) + r1 / 2)
        predicted = max(serial, 0) + r1 * (cpu2 / cpu1) / 2
        inf = m(1, lambda c: c["inference_p50_ms"]) / m(2, lambda c: c["inference_p50_ms"])
        out += [f"**{prec}**: preprocess + inference {t1:.1f} ms at 1 thread, {t2:.1f} ms at 2 (means; speed-up "
                f"{t1 / t2:.2f}; inference p50s alone {inf:.2f}); regions {r1:.1f} ms of it at 1 thread "
                f"({100 * r1 / t1:.1f} %), serial {serial:.1f} ms: Amdahl bound {bound:.2f}; regions' CPU at 2 "
                f"threads {cpu2:.1f} ms vs {cpu1:.1f} ms at 1 (× {cpu2 / cpu1:.3f}); predicted 2-thread time "
                f"{predicted:.1f} ms, measured {t2:.1f} (rest: the hand-out, {t2 - predicted:.1f} ms).", "",
                "| region site | regions | chunks | 1 thr. CPU ms | 2 thr. caller CPU ms | 2 thr. helpers ms | "
                "CPU × | 2 thr. wall ms | end wait ms | helper join µs |",
                "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]

        def cpu_at_1(n):
            return m(1, lambda c: c["sites"].get(n, {}).get("caller_cpu_ns", 0))

        names = sorted({n for c in cs[1] for n in c["sites"]}, key=lambda n: -cpu_at_1(n))
        for n in names:
            def g(t, k):
                return m(t, lambda c: c["sites"].get(n, {}).get(k, 0))
            c1, c2, h2 = g(1, "caller_cpu_ns"), g(2, "caller_cpu_ns"), g(2, "helper_ns")
            joins = g(2, "helper_joins")
            out.append(f"| {n} | {g(1, 'regions'):.0f} | {g(2, 'chunks'):.0f} | {c1:.2f} | {c2:.2f} | {h2:.2f} | "
                       f"{(c2 + h2) / c1 if c1 else 0:.2f} | {g(2, 'wall_ns'):.2f} | {g(2, 'end_wait_ns'):.2f} | "
                       f"{1000 * g(2, 'join_latency_ns') / joins if joins else 0:.0f} |")
        out += ["", "| threads | main thread CPU ms | other threads' CPU ms | main run-queue wait ms | "
                "others' run-queue wait ms |", "|---:|---:|---:|---:|---:|"]
        for t in (1, 2):
            out.append(f"| {t} | {m(t, lambda c: c['run_ms']['main']):.1f} | {m(t, lambda c: c['run_ms']['other']):.1f}"
                       f" | {m(t, lambda c: c['runqueue_wait_ms']['main']):.1f} | "
                       f"{m(t, lambda c: c['runqueue_wait_ms']['other']):.1f} |")
        out.append("")
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    main()
