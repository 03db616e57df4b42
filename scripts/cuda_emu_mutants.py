#!/usr/bin/env python3
"""Plants the mutations of tests/cuda_emu/mutations.tsv into the CUDA backend's sources, one at a time, rebuilds
the cuda-emu plugin (incrementally: the one changed file) and runs the cuda-emu tests each names: a mutant is
killed when those tests fail. The source file is restored after each, whatever happens (also on Ctrl-C).

  scripts/cuda_emu_mutants.py [--build build] [--only NAME ...] [--jobs 2]

Exit status 0 when every mutant was killed, 1 when one survived, 2 for a bad mutation line (text not found exactly
once). Standard library only.
"""
import argparse
import os
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def read_mutations(path):
    out = []
    with open(path, encoding="utf-8") as f:
        for n, line in enumerate(f, 1):
            line = line.rstrip("\n")
            if not line or line.startswith("#"):
                continue
            parts = line.split("\t")
            if len(parts) != 5:
                sys.exit(f"{path}:{n}: expected 5 tab-separated fields, got {len(parts)}")
            name, rel, find, repl, tests = parts
            out.append({"name": name, "file": rel, "find": find.replace("\\n", "\n"),
                        "replace": repl.replace("\\n", "\n"), "tests": tests})
    return out


def run(cmd, log):
    t0 = time.time()
    with open(log, "a", encoding="utf-8") as f:
        f.write(f"$ {' '.join(cmd)}\n")
        f.flush()
        rc = subprocess.call(cmd, stdout=f, stderr=subprocess.STDOUT)
    return rc, time.time() - t0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", default=os.path.join(ROOT, "build"), help="a configured build with cuda-emu")
    ap.add_argument("--only", nargs="*", default=[], help="mutation names to run (default: all)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--list", default=os.path.join(ROOT, "tests", "cuda_emu", "mutations.tsv"))
    a = ap.parse_args(argv)
    mutations = [m for m in read_mutations(a.list) if not a.only or m["name"] in a.only]
    log = os.path.join(a.build, "cuda_emu_mutants.log")
    open(log, "w").close()
    results = []
    for m in mutations:
        path = os.path.join(ROOT, m["file"])
        with open(path, encoding="utf-8") as f:
            original = f.read()
        if original.count(m["find"]) != 1:
            print(f"{m['name']}: the text to mutate occurs {original.count(m['find'])} times in {m['file']} "
                  "(must be exactly once): update tests/cuda_emu/mutations.tsv", file=sys.stderr)
            return 2
        try:
            with open(path, "w", encoding="utf-8") as f:
                f.write(original.replace(m["find"], m["replace"]))
            rc_build, t_build = run(["cmake", "--build", a.build, "-j", str(a.jobs), "--target", "pixood_cuda_emu"], log)
            if rc_build != 0:
                results.append((m["name"], "killed (does not build)", t_build, 0.0))
                continue
            rc, t_test = run(["ctest", "--test-dir", a.build, "-L", "cuda-emu", "-R", m["tests"], "-j", str(a.jobs),
                              "--timeout", "300"], log)
            results.append((m["name"], "killed" if rc != 0 else "SURVIVED", t_build, t_test))
        finally:
            with open(path, "w", encoding="utf-8") as f:
                f.write(original)
    run(["cmake", "--build", a.build, "-j", str(a.jobs), "--target", "pixood_cuda_emu"], log)  # the real sources again
    print(f"{'mutation':<26} {'result':<26} {'rebuild s':>9} {'tests s':>8}")
    for name, res, tb, tt in results:
        print(f"{name:<26} {res:<26} {tb:9.0f} {tt:8.0f}")
    print(f"(log: {log})")
    return 0 if all(r[1].startswith("killed") for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
