#!/usr/bin/env python3
"""Mutation check of the test suite (`./run mutants`, docs/contributing.md): every plausible one-line bug of the
lists under tests/mutants/ must make a test fail.

The mutants are applied to a scratch copy of the working tree (build-mutants/src, never the tree itself), built
incrementally in one build folder (build-mutants/src/build, reused between runs: a mutant recompiles its own file and
relinks the library), and checked with the tests each mutant names (a CTest regex, and optionally a pytest
selection run in the project venv against the scratch build's Python module). A mutant survives when its tests
still pass. The unmutated copy is built and its tests run first: a failure there stops the run.

List format (TOML, one file per area; other areas add their own file). The tab-separated form of
tests/cuda_emu/mutations.tsv (name, file, find, replace, CTest regex) is read too: --list FILE.tsv.

    cmake_args = ["-DPIXOOD_CUDA_EMU=ON"]   # optional, per file: configure options its mutants need (the scratch
                                         # build is configured once with CUDA and cuda-emu off, then these)
    [[mutant]]
    id = "cpu-layernorm-variance"        # unique over all lists
    file = "src/backend/cpu/layer_norm.cpp"
    find = "v / static_cast<float>(dim) + eps"     # exact text, occurring once in the file
    replace = "v + eps"
    tests = '^unit\\.Detector\\.'       # regex (Python's) of the CTest names that must fail ("" with pytest only)
    pytest = "tests/python_module/test_module.py -k rgb"   # optional
    bug = "what real bug this stands for"

Exit status: 0 when every mutant was killed, 1 when one survived or a list entry is stale (its text not found
once, or the mutant does not compile), 2 for a bad command line.
"""
import argparse
import filecmp
import os
import re
import shlex
import shutil
import subprocess
import sys
import time
import tomllib

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def read_tsv(path):
    """The tab-separated form (tests/cuda_emu/mutations.tsv), read by that list's own runner's parser."""
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from cuda_emu_mutants import read_mutations
    return {"mutant": [{"id": m["name"], "file": m["file"], "find": m["find"], "replace": m["replace"],
                        "tests": m["tests"], "bug": m["name"]} for m in read_mutations(path)]}


def load_lists(paths):
    mutants, cmake_args = [], []
    for path in paths:
        if path.endswith(".tsv"):
            data = read_tsv(path)
        else:
            with open(path, "rb") as f:
                data = tomllib.load(f)
        for a in data.get("cmake_args", []):
            if a not in cmake_args:
                cmake_args.append(a)
        for m in data.get("mutant", []):
            missing = [k for k in ("id", "file", "find", "replace", "bug") if k not in m]
            if missing or not (m.get("tests") or m.get("pytest")):
                sys.exit(f"{path}: mutant {m.get('id', '?')}: missing {missing or ['tests or pytest']}")
            m["list"] = os.path.relpath(path, ROOT)
            mutants.append(m)
    ids = [m["id"] for m in mutants]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        sys.exit(f"duplicate mutant ids: {', '.join(dup)}")
    return mutants, cmake_args


def tree_files():
    out = subprocess.run(["git", "-C", ROOT, "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                         check=True, capture_output=True).stdout.decode()
    return [p for p in out.split("\0") if p and os.path.isfile(os.path.join(ROOT, p))]


def sync(src):
    """The scratch copy = the working tree's files; unchanged files keep their time stamps (incremental builds)."""
    files = set(tree_files())
    for rel in files:
        a, b = os.path.join(ROOT, rel), os.path.join(src, rel)
        if os.path.isfile(b) and filecmp.cmp(a, b, shallow=False):
            continue
        os.makedirs(os.path.dirname(b), exist_ok=True)
        shutil.copyfile(a, b)
        shutil.copymode(a, b)
    for top, dirs, names in os.walk(src):
        rel_top = os.path.relpath(top, src)
        if rel_top == ".":
            dirs[:] = [d for d in dirs if d not in (".venv", "build")]
        for n in names:
            rel = os.path.normpath(os.path.join(rel_top, n))
            if rel not in files and not os.path.islink(os.path.join(top, n)):
                os.remove(os.path.join(top, n))
    venv = os.path.join(ROOT, ".venv")
    if os.path.isdir(venv) and not os.path.lexists(os.path.join(src, ".venv")):
        os.symlink(venv, os.path.join(src, ".venv"))


def run(cmd, log, **kw):
    with open(log, "w") as f:
        return subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT, **kw).returncode


def failed_tests(log):
    text = open(log, errors="replace").read()
    names = re.findall(r"^\s*\d+ - (\S+).* \((?:Failed|Timeout|SEGFAULT|Subprocess aborted|Exception|Child aborted|"
                       r"ILLEGAL|BUS|OTHER_FAULT|Not Run)\)\s*$", text, re.M)
    return names


def ctest_numbers(build, patterns):
    """The numbers of the tests whose names match any of the (Python) regexes: CTest's own regex allows too few
    groups for the union of a list's patterns."""
    out = subprocess.run(["ctest", "--test-dir", build, "-N"], check=True, capture_output=True, text=True).stdout
    tests = re.findall(r"^\s*Test\s+#(\d+): (\S+)", out, re.M)
    return [n for n, name in tests if any(re.search(p, name) for p in patterns)]


def check(m, build, src, jobs, timeout, logdir):
    """Runs the mutant's tests; returns the names of the tests that failed (empty: it survived)."""
    killers = []
    if m.get("tests"):
        log = os.path.join(logdir, m["id"] + ".ctest.log")
        numbers = ctest_numbers(build, m["tests"] if isinstance(m["tests"], list) else [m["tests"]])
        if not numbers:
            sys.exit(f"[mutants] {m['id']}: no test matches {m['tests']}")
        rc = run(["ctest", "--test-dir", build, "-I", "0,0,0," + ",".join(numbers), "-j", str(jobs), "--timeout",
                  str(timeout), "--output-on-failure"], log)
        if rc != 0:
            killers += failed_tests(log) or [f"ctest exit {rc} (see {log})"]
    if m.get("pytest"):
        log = os.path.join(logdir, m["id"] + ".pytest.log")
        env = dict(os.environ, PIXOOD_CLI=os.path.join(build, "pixood"), PYTHONPATH=os.path.join(build, "python"),
                   OMP_NUM_THREADS="2")
        rc = run([os.path.join(src, ".venv", "bin", "python"), "-m", "pytest", "-q", "-p", "no:cacheprovider", "-x",
                  *shlex.split(m["pytest"])], log, cwd=src, env=env, timeout=timeout * 4)
        if rc != 0:
            text = open(log, errors="replace").read()
            killers += re.findall(r"^FAILED (\S+)", text, re.M) or [f"pytest exit {rc}"]
    return killers


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--list", action="append", dest="lists",
                    help="a mutant list (default: every tests/mutants/*.toml)")
    ap.add_argument("--only", help="comma-separated mutant ids")
    ap.add_argument("--dir", default=os.environ.get("PIXOOD_MUTANTS_DIR", os.path.join(ROOT, "build-mutants")),
                    help="scratch folder: src/ (the copy, with its build/), logs/ (default build-mutants/)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 2)
    ap.add_argument("--timeout", type=int, default=600, help="seconds per test")
    ap.add_argument("--cmake-arg", action="append", default=[],
                    help="a configure option of the scratch build (applied when it is first configured)")
    ap.add_argument("--no-baseline", action="store_true", help="skip the unmutated run (its build is still made)")
    a = ap.parse_args()
    lists = a.lists or sorted(os.path.join(ROOT, "tests", "mutants", f)
                              for f in os.listdir(os.path.join(ROOT, "tests", "mutants")) if f.endswith(".toml"))
    mutants, cmake_args = load_lists(lists)
    cmake_args += a.cmake_arg
    if a.only:
        want = a.only.split(",")
        unknown = [i for i in want if i not in {m["id"] for m in mutants}]
        if unknown:
            ap.error(f"unknown mutant ids: {', '.join(unknown)}")
        mutants = [m for m in mutants if m["id"] in want]
    # The build folder sits where build/ sits in the tree, so that ccache (base_dir = the source folder) sees the
    # same relative paths and the first build is mostly cache hits.
    src, logdir = os.path.join(a.dir, "src"), os.path.join(a.dir, "logs")
    build = os.path.join(src, "build")
    os.makedirs(logdir, exist_ok=True)
    t_start = time.monotonic()
    print(f"[mutants] {len(mutants)} mutant(s) from {', '.join(os.path.relpath(p, ROOT) for p in lists)}; "
          f"scratch copy {os.path.relpath(src, ROOT)}", flush=True)
    sync(src)
    if not os.path.exists(os.path.join(build, "build.ninja")):
        args = ["-DCMAKE_BUILD_TYPE=Release", "-DPIXOOD_BUILD_BENCHMARKS=OFF", "-DPIXOOD_CUDA=OFF",
                "-DPIXOOD_CUDA_EMU=OFF",
                "-DCMAKE_LINK_DEPENDS_NO_SHARED=ON", *cmake_args]
        subprocess.run(["cmake", "-S", src, "-B", build, "-G", "Ninja", *args], check=True, stdout=subprocess.DEVNULL)
    build_cmd = ["cmake", "--build", build, "-j", str(a.jobs)]
    if run(build_cmd, os.path.join(logdir, "baseline.build.log")) != 0:
        sys.exit(f"[mutants] the unmutated copy does not build: {os.path.join(logdir, 'baseline.build.log')}")
    if not a.no_baseline:
        base = {"id": "baseline", "tests": [m["tests"] for m in mutants if m.get("tests")],
                "pytest": " ".join(dict.fromkeys(m["pytest"] for m in mutants if m.get("pytest"))) or None}
        t0 = time.monotonic()
        bad = check(base, build, src, a.jobs, a.timeout, logdir)
        if bad:
            sys.exit(f"[mutants] the unmutated copy fails its tests: {', '.join(bad)} (logs in {logdir})")
        print(f"[mutants] unmutated: every selected test passes ({time.monotonic() - t0:.0f} s)", flush=True)
    rows = []
    for k, m in enumerate(mutants, 1):
        t0 = time.monotonic()
        path = os.path.join(src, m["file"])
        original = open(path, encoding="utf-8").read() if os.path.isfile(path) else None
        n = original.count(m["find"]) if original is not None else 0
        if n != 1:
            result, killers = "stale", [f"text found {n} times in {m['file']}"]
        else:
            with open(path, "w", encoding="utf-8") as f:
                f.write(original.replace(m["find"], m["replace"]))
            try:
                if run(build_cmd, os.path.join(logdir, m["id"] + ".build.log")) != 0:
                    result, killers = "stale", ["does not compile"]
                else:
                    killers = check(m, build, src, a.jobs, a.timeout, logdir)
                    result = "killed" if killers else "SURVIVED"
            finally:
                with open(path, "w", encoding="utf-8") as f:
                    f.write(original)
        dt = time.monotonic() - t0
        rows.append((m, result, killers, dt))
        shown = ", ".join(killers[:3]) + (f" (+{len(killers) - 3})" if len(killers) > 3 else "")
        print(f"[mutants] {k}/{len(mutants)} {m['id']}: {result} in {dt:.0f} s: {shown}", flush=True)
    run(build_cmd, os.path.join(logdir, "restore.build.log"))  # leave the scratch build unmutated
    total = time.monotonic() - t_start
    lines = ["| mutant | file | bug | result | failing tests | s |", "|---|---|---|---|---|---|"]
    for m, result, killers, dt in rows:
        shown = ", ".join(f"`{x}`" for x in killers[:3]) + (f" (+{len(killers) - 3})" if len(killers) > 3 else "")
        lines.append(f"| `{m['id']}` | `{m['file']}` | {m['bug']} | {result} | {shown} | {dt:.0f} |")
    survivors = [m["id"] for m, r, _, _ in rows if r == "SURVIVED"]
    stale = [m["id"] for m, r, _, _ in rows if r == "stale"]
    summary = (f"{len(rows)} mutant(s): {len(rows) - len(survivors) - len(stale)} killed, {len(survivors)} survived"
               f"{' (' + ', '.join(survivors) + ')' if survivors else ''}, {len(stale)} stale"
               f"{' (' + ', '.join(stale) + ')' if stale else ''}; {total / 60:.1f} min (load "
               f"{os.getloadavg()[0]:.1f})")
    report = "\n".join(lines + ["", summary, ""])
    with open(os.path.join(a.dir, "report.md"), "w") as f:
        f.write(report)
    print("\n" + report + f"(also {os.path.relpath(os.path.join(a.dir, 'report.md'), ROOT)})")
    return 1 if survivors or stale else 0


if __name__ == "__main__":
    sys.exit(main())
