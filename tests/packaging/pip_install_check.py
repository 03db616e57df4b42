"""`pip install .` as a new user runs it: a fresh venv (no system or user site-packages, no PYTHONPATH), pip's
build isolation on, the build requirements of pyproject.toml and the runtime NumPy from a local wheelhouse
(./run venv downloads python/requirements-build.txt into .venv/wheelhouse/; --no-index, so nothing else can leak
in), bounded in time. Then, outside the source tree, the installed package detects on a small model and its type
stubs are there. Standard library only (CTest python.pip_install).

The compile is cheap after ./run build: the wheel is built with the main build's flags, so ccache (shared, paths
relative to the source tree) answers every object; the build folder build-pip-<tag>/ is kept for the next run.
"""
import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time


def fail(msg):
    print(f"pip_install_check: FAIL: {msg}", flush=True)
    sys.exit(1)


def clean_env(wheelhouse):
    keep = ("PATH", "HOME", "LANG", "LC_ALL", "TMPDIR", "CCACHE_DIR", "CCACHE_CONFIGPATH", "CUDACXX", "TERM")
    env = {k: v for k, v in os.environ.items() if k in keep}
    env.update({
        "PYTHONNOUSERSITE": "1",
        "PIP_CONFIG_FILE": os.devnull,
        "PIP_NO_INDEX": "1",
        "PIP_FIND_LINKS": wheelhouse,
        "PIP_DISABLE_PIP_VERSION_CHECK": "1",
        "PIP_NO_CACHE_DIR": "1",
        # Two compile jobs at most: the suite runs beside it on a 2-core machine.
        "CMAKE_BUILD_PARALLEL_LEVEL": os.environ.get("PIXOOD_JOBS", "2"),
    })
    return env


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--source", required=True, help="the repository root")
    ap.add_argument("--wheelhouse", required=True, help="wheels of python/requirements-build.txt")
    ap.add_argument("--python", default="/usr/bin/python3", help="the interpreter the venv is made from")
    ap.add_argument("--cli", required=True, help="build/pixood, to write the small model")
    ap.add_argument("--timeout", type=float, default=1200, help="seconds for pip install")
    a = ap.parse_args()
    a.source, a.wheelhouse, a.cli = (os.path.abspath(p) for p in (a.source, a.wheelhouse, a.cli))

    if not os.path.isdir(a.wheelhouse) or not os.listdir(a.wheelhouse):
        fail(f"no wheelhouse at {a.wheelhouse}: run ./run venv (it downloads python/requirements-build.txt there)")
    with open(os.path.join(a.source, "pyproject.toml")) as f:
        requires = re.search(r"^requires\s*=\s*\[(.*?)\]", f.read(), re.M | re.S).group(1)
    wheels = " ".join(os.listdir(a.wheelhouse)).lower().replace("-", "_")
    for req in re.findall(r'"([A-Za-z0-9_.-]+)', requires):
        if req.lower().replace("-", "_") not in wheels:
            fail(f"pyproject.toml requires {req}, which python/requirements-build.txt does not list")

    work = tempfile.mkdtemp(prefix="pixood-pip-")
    try:
        env = clean_env(a.wheelhouse)
        venv = os.path.join(work, "venv")
        subprocess.run([a.python, "-m", "venv", venv], check=True, env=env)
        py = os.path.join(venv, "bin", "python")
        t0 = time.monotonic()
        log_path = os.path.join(work, "pip.log")
        with open(log_path, "w") as log:
            try:
                p = subprocess.run([py, "-m", "pip", "install", "-v", a.source], env=env, stdout=log,
                                   stderr=subprocess.STDOUT, timeout=a.timeout, cwd=work)
            except subprocess.TimeoutExpired:
                p = None
        seconds = time.monotonic() - t0
        with open(log_path, errors="replace") as f:
            out = f.read()
        if p is None or p.returncode != 0:
            print(out[-6000:])
            fail(f"pip install . {'timed out after %.0f s' % a.timeout if p is None else 'exit %d' % p.returncode}")
        steps = re.findall(r"^\s*\[(\d+)/(\d+)\]", out, re.M)
        if not steps:
            print(out[-3000:])
            fail("pip install -v printed no build progress ([k/n] lines)")
        print(f"pip install . took {seconds:.1f} s ({steps[-1][1]} build steps shown)")

        # Outside the source tree: the installed package, not python/pixood.
        model = os.path.join(work, "m.pixood")
        subprocess.run([a.cli, "random-model", "--arch", "dinov3_vits16", "--depth", "1", "--embed-dim", "32",
                        "--heads", "2", "--mlp", "64", "--classes", "3", "--prototypes", "2", "--size", "32",
                        "--out", model], check=True, env=env, stdout=subprocess.DEVNULL)
        probe = (
            "import os, sys, numpy as np, pixood\n"
            "site = os.path.dirname(pixood.__file__)\n"
            f"assert site.startswith({venv!r}), site\n"
            "assert os.path.isfile(os.path.join(site, '_pixood.pyi')), 'no type stubs'\n"
            "import pixood.onnx_runtime\n"
            f"r = pixood.Model({model!r}).session(threads=1).detect(np.zeros((24, 40, 3), np.uint8))\n"
            "assert r.anomaly.shape == (24, 40) and np.isfinite(r.anomaly).all()\n"
            "print('installed pixood', pixood.version(), 'from', site)\n")
        q = subprocess.run([py, "-c", probe], env=env, cwd=work, capture_output=True, text=True, timeout=120)
        print(q.stdout + q.stderr)
        if q.returncode != 0:
            fail("the installed package does not import or detect")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print("pip_install_check: ok")


if __name__ == "__main__":
    main()
