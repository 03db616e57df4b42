"""python -m pixood.ray on a local Ray cluster: `ray start --head` plus a second node process, loopback only,
one CPU each, stopped at the end (about 20 s of Ray start-up and shut-down).

Reference: the CLI of the same build with the same threads per session (--threads 1: the maps, hence the
histograms, are bit-identical for equal thread counts): `pixood eval`'s whole report folder (report.json but
its wall-clock "seconds", report.md, frames.csv, the PR / ROC plots, the worst-frame overlays) and `pixood
detect`'s files, compared byte for byte.
"""
import json
import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import HERE, ROOT, cli, frame
from pngio import write_png

VENV_BIN = os.path.dirname(sys.executable)
TIMEOUT = 180


def ray_env():
    env = dict(os.environ)
    env.update(RAY_AUTH_MODE="disabled", RAY_USAGE_STATS_ENABLED="0", OMP_NUM_THREADS="1",
               PATH=VENV_BIN + os.pathsep + env.get("PATH", ""))
    return env


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    port = free_port()
    env = ray_env()
    ray = os.path.join(VENV_BIN, "ray")
    common = ["--node-ip-address", "127.0.0.1", "--num-cpus", "1", "--disable-usage-stats"]
    subprocess.run([ray, "start", "--head", "--port", str(port), "--include-dashboard=false", *common], env=env,
                   check=True, capture_output=True, timeout=TIMEOUT)
    try:
        subprocess.run([ray, "start", "--address", f"127.0.0.1:{port}", *common], env=env, check=True,
                       capture_output=True, timeout=TIMEOUT)
        yield f"127.0.0.1:{port}"
    finally:
        subprocess.run([ray, "stop", "--force"], env=env, capture_output=True, timeout=TIMEOUT)


@pytest.fixture(scope="module")
def eval_root(work):
    """16 frames (image + obstacle mask) of a folder dataset."""
    root = work / "ray_eval"
    (root / "images").mkdir(parents=True)
    (root / "masks").mkdir()
    for i in range(16):
        img, _, mask = frame(i)
        write_png(root / "images" / f"r{i:02d}.png", img)
        write_png(root / "masks" / f"r{i:02d}.png", mask)
    return root


def pixood_ray(*args, cluster, wait=True):
    cmd = [sys.executable, "-m", "pixood.ray", *map(str, args), "--address", cluster, "--threads", "1"]
    if not wait:
        return subprocess.Popen(cmd, env=ray_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    r = subprocess.run(cmd, env=ray_env(), capture_output=True, text=True, timeout=TIMEOUT)
    assert r.returncode == 0, f"{cmd} failed ({r.returncode}):\n{r.stdout}\n{r.stderr}"
    return r.stdout


def report_files(out):
    """The report folder's files (not the resume state) as {relative path: bytes}; report.json without its
    wall-clock seconds."""
    files = {}
    for p in sorted(out.rglob("*")):
        rel = p.relative_to(out).as_posix()
        if p.is_file() and not rel.startswith(("state/", ".pixood-ray/")):
            files[rel] = p.read_bytes()
    report = json.loads(files.pop("report.json"))
    report.pop("seconds")
    files["report.json"] = json.dumps(report, sort_keys=True).encode()
    return files


def cli_report(model, root, out, *extra):
    cli("eval", "--dataset", "folder", "--root", root, "--model", model, "--threads", "1", "--out", out, *extra)
    return report_files(out)


def assert_same_report(got, want):
    assert sorted(got) == sorted(want)
    for name in want:
        assert got[name] == want[name], name
    assert any(n.startswith("overlays/") for n in want) and "frames.csv" in want and "pr_labels.png" in want


def test_sharded_eval_equals_cli(model, eval_root, work, cluster):
    """With --segments: the shards' cached maps are merged and the driver runs the segment pass."""
    want = cli_report(model, eval_root, work / "cli_eval_seg", "--segments")
    run = json.loads(want["report.json"])["runs"][0]
    assert "segments" in run and run["pixels"]["positives"] > 0 and 0 < run["ap"] < 1
    out = work / "ray_eval_out"
    args = ["eval", "--model", model, "--dataset", "folder", "--root", eval_root, "--out", out, "--workers", "2",
            "--batch", "3", "--segments"]
    log = pixood_ray(*args, cluster=cluster)
    assert "0 done, 6 to compute" in log
    assert_same_report(report_files(out), want)
    # A rerun computes nothing and reports the same.
    log = pixood_ray(*args, cluster=cluster)
    assert "6 done, 0 to compute" in log
    assert_same_report(report_files(out), want)


def worker_pids(name):
    pids = []
    for p in os.listdir("/proc"):
        if p.isdigit():
            try:
                cmd = open(f"/proc/{p}/cmdline", "rb").read().decode(errors="replace")
            except OSError:
                continue
            if cmd.startswith("ray::" + name):
                pids.append(int(p))
    return pids


def test_worker_killed_mid_run(model, eval_root, work, cluster):
    """SIGKILL of one worker after the first finished shard: Ray restarts the actor and reruns its task; the
    report still equals the CLI's."""
    want = cli_report(model, eval_root, work / "cli_eval")
    out = work / "ray_eval_killed"
    state = out / ".pixood-ray"
    proc = pixood_ray("eval", "--model", model, "--dataset", "folder", "--root", eval_root, "--out", out,
                      "--workers", "2", "--batch", "1", cluster=cluster, wait=False)
    deadline, killed = time.time() + TIMEOUT, None
    while time.time() < deadline and proc.poll() is None:
        shards = list(state.glob("shard_*.done")) if state.exists() else []
        pids = worker_pids("_EvalWorker")
        if shards and pids:
            killed = (len(shards), pids[0])
            os.kill(pids[0], signal.SIGKILL)
            break
        time.sleep(0.02)
    log, _ = proc.communicate(timeout=TIMEOUT)
    assert proc.returncode == 0, log
    assert killed is not None, f"no worker to kill before the run ended:\n{log}"
    assert killed[0] < 16, f"the kill came after the last shard ({killed})"
    assert (state / "merged").exists() and len(list(state.glob("shard_*.done"))) == 16
    assert_same_report(report_files(out), want)


def test_ray_detect_equals_cli(model, eval_root, work, cluster):
    images = eval_root / "images"
    cli("detect", "--model", model, "--input", images, "--output", work / "cli_det", "--threads", "1")
    out = work / "ray_det"
    log = pixood_ray("detect", "--model", model, "--input", images, "--output", out, "--workers", "2",
                     cluster=cluster)
    assert "16 computed" in log
    for i in range(16):
        for suffix in (".anomaly.npy", ".overlay.png"):
            a = (work / "cli_det" / f"r{i:02d}{suffix}").read_bytes()
            assert (out / f"r{i:02d}{suffix}").read_bytes() == a, f"r{i:02d}{suffix}"
    # A rerun skips the finished frames; a removed output is redone.
    (out / "r03.overlay.png").unlink()
    log = pixood_ray("detect", "--model", model, "--input", images, "--output", out, "--workers", "2",
                     cluster=cluster)
    assert "1 computed, 15 already done" in log
    assert np.array_equal(np.load(out / "r03.anomaly.npy"), np.load(work / "cli_det" / "r03.anomaly.npy"))
