"""The Python module pixood against the C++ CLI: the same maps bit for bit, clear errors, no leak, parallel sessions.

Reference: `pixood detect` (the CLI, same build) writes NAME.anomaly.npy; the module must give the identical
float32 array (np.array_equal, tolerance 0) for the same model, image and options.
"""
import gc
import os
import threading
import time

import numpy as np
import pytest

from conftest import cli, frame
from pngio import scene, write_png


def load_u8(path):
    from pngio import read_png_rgb
    return read_png_rgb(path).astype(np.uint8)  # 0-255 as float32


@pytest.mark.parametrize("options", [[], ["--precision", "bf16"], ["--precision", "int8"], ["--scoring", "exact", "--classes", "all"]])
def test_detect_equals_cli_npy(pixood_module, model, dataset, work, options):
    out = work / ("cli_" + "_".join(o.strip("-") for o in options))
    images = dataset / "eval/images"
    cli("detect", "--model", model, "--input", images, "--output", out, "--threads", "1", *options)
    kw = dict(zip([o.strip("-") for o in options[::2]], options[1::2]))
    m = pixood_module.Model(str(model))
    s = m.session(threads=1, **kw)
    for i in range(3):
        ref = np.load(out / f"e{i}.anomaly.npy")
        img = load_u8(images / f"e{i}.png")
        r = s.detect(img)
        assert r.anomaly.dtype == np.float32 and r.anomaly.shape == ref.shape
        assert np.array_equal(r.anomaly, ref), f"e{i}: max|diff| {np.abs(r.anomaly - ref).max()}"
        # float32 [H, W, 3] in [0, 1] (what the CLI decodes the PNG to) and planar float32 give the same map.
        f = img.astype(np.float32) / np.float32(255)
        assert np.array_equal(s.detect(f).anomaly, ref)
        assert np.array_equal(s.detect(np.ascontiguousarray(f.transpose(2, 0, 1)), layout="chw").anomaly, ref)
    assert ref.std() > 1e-3, "degenerate reference map"


def test_result_arrays_are_views(pixood_module, model):
    s = pixood_module.Model(str(model)).session(threads=1, class_scores=True, class_map=True)
    img, _, _ = frame(3, 224, 112)
    r = s.detect(img)
    a = r.anomaly
    assert not a.flags.owndata and a.base is not None  # references the result's memory
    a2 = r.anomaly
    assert np.shares_memory(a, a2)  # both views of the same buffer, no copy per access
    del r
    gc.collect()
    assert a.shape == (112, 224) and np.isfinite(a).all()  # the array keeps the result alive
    r = s.detect(img)
    assert r.class_scores.shape == (len(r.classes), 112, 224) and r.class_scores.dtype == np.float32
    assert r.class_map.shape == (112, 224) and r.class_map.dtype == np.uint8
    assert np.array_equal(np.asarray(r.anomaly), 1 - r.class_scores.max(axis=0)) or np.allclose(
        r.anomaly, 1 - r.class_scores.max(axis=0), atol=1e-6)
    assert set(r.times) >= {"backbone_ms", "total_ms"} and r.times["total_ms"] > 0
    assert r.grid[0] > 0 and r.grid[1] > 0


def test_strided_rows_zero_copy(pixood_module, model):
    """A crop of a larger frame (strided rows, contiguous pixels) is read in place and equals the copied crop."""
    s = pixood_module.Model(str(model)).session(threads=1)
    big, _, _ = frame(4, 448, 224)
    crop = big[20:132, 30:254]
    assert not crop.flags.c_contiguous
    assert np.array_equal(s.detect(crop).anomaly, s.detect(np.ascontiguousarray(crop)).anomaly)


def test_info_and_runtime(pixood_module, model):
    m = pixood_module.Model(str(model))
    info = m.info
    assert info["classes"] == ["road", "building", "sky"] and info["label"] == 112
    assert info["backbone"]["embed_dim"] == 64
    assert "cpu" in pixood_module.available_backends() and "fp32" in pixood_module.backend_precisions("cpu")
    s = m.session(precision="bf16", threads=2, label=56)
    assert s.label == 56 and s.options["precision"] == "bf16" and s.options["threads"] == 2
    assert pixood_module.__version__ == pixood_module.version()


@pytest.mark.skipif(not os.environ.get("PIXOOD_TEST_BACKEND_PLUGIN"), reason="no test backend plugin path given")
def test_plugin_backend_by_name(model):
    """A plugin backend ($PIXOOD_BACKEND_PLUGINS: tests/plugin/, ref as "ref-alias") is chosen by its name and gives
    ref's map bit for bit (a fresh process: the registry reads the variable once)."""
    import subprocess
    import sys
    code = ("import sys, numpy as np, pixood\n"
            "assert 'ref-alias' in pixood.available_backends(), pixood.available_backends()\n"
            "m = pixood.Model(sys.argv[1])\n"
            "img = np.full((48, 64, 3), 120, np.uint8)\n"
            "a = m.session(backend='ref-alias', threads=1)\n"
            "assert a.options['backend'] == 'ref-alias', a.options\n"
            "assert np.array_equal(a.detect(img).anomaly, m.session(backend='ref', threads=1).detect(img).anomaly)\n"
            "try:\n"
            "    m.session(backend='gpu9000')\n"
            "except ValueError as e:\n"
            "    assert 'ref-alias' in str(e), e\n"
            "else:\n"
            "    raise SystemExit('gpu9000 accepted')\n")
    env = dict(os.environ, PIXOOD_BACKEND_PLUGINS=os.environ["PIXOOD_TEST_BACKEND_PLUGIN"])
    r = subprocess.run([sys.executable, "-c", code, str(model)], env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr


def test_bad_input_raises(pixood_module, model):
    pixood = pixood_module
    m = pixood.Model(str(model))
    s = m.session(threads=1)
    img, _, _ = frame(5, 224, 112)
    cases = [
        (img.astype(np.int32), "dtype must be uint8"),
        (img.astype(np.float64), "dtype must be uint8"),
        (img[..., :2], "expected 3 channels"),
        (np.zeros((112, 224, 4), np.uint8), "expected 3 channels"),
        (img[..., 0], "expected 3 dimensions"),
        (img[:, ::2], "contiguous rows"),
        (img[..., ::-1], "contiguous rows"),
        (np.asfortranarray(img.astype(np.float32) / 255), "C-contiguous"),
        (np.zeros((0, 10, 3), np.uint8), "empty"),
    ]
    for bad, message in cases:
        with pytest.raises(pixood.ArgumentError, match=message):
            s.detect(bad)
    with pytest.raises(pixood.ArgumentError, match="layout"):
        s.detect(img, layout="nhwc")
    with pytest.raises(pixood.ArgumentError, match="chw"):
        s.detect(img, layout="chw")
    with pytest.raises(TypeError):
        s.detect("not an image")
    # ArgumentError is a ValueError and a pixood.Error.
    with pytest.raises(ValueError, match="unknown backend 'gpu'"):
        m.session(backend="gpu")
    with pytest.raises(pixood.ArgumentError, match="precision"):
        m.session(precision="int4")
    with pytest.raises(pixood.ArgumentError, match="nosuchclass"):
        m.session(classes="road,nosuchclass")
    with pytest.raises(pixood.Error, match="nope.pixood"):
        pixood.Model("nope.pixood")
    # Closed objects: a clear error, never a crash; a session outlives its model's handle.
    m.close()
    assert m.closed
    with pytest.raises(pixood.ArgumentError, match="model is closed"):
        m.session()
    with pytest.raises(pixood.ArgumentError, match="model is closed"):
        m.info
    assert s.detect(img).anomaly.shape == (112, 224)
    s.close()
    with pytest.raises(pixood.ArgumentError, match="session is closed"):
        s.detect(img)
    with pixood.Model(str(model)) as m2:
        pass
    assert m2.closed


def test_float_images_in_0_255_are_refused(pixood_module, model):
    """Issue 24: float32 0-255 images (the docs say [0, 1]) ran and gave a different map; now refused with the range."""
    s = pixood_module.Model(str(model)).session(threads=1)
    img, _, _ = frame(5, 224, 112)
    ok = s.detect(img.astype(np.float32) / 255).anomaly
    assert np.array_equal(ok, s.detect(img).anomaly)
    with pytest.raises(pixood_module.Error, match=r"float values must lie in \[0, 1\] \(RGB / 255\), but they span "
                                                  r"\[[0-9.]+, 2[0-9][0-9]\].*an 8-bit image\? divide it by 255"):
        s.detect(img.astype(np.float32))
    chw = np.ascontiguousarray((img.astype(np.float32) / 255).transpose(2, 0, 1))
    chw[1, 3, 4] = -0.5
    with pytest.raises(pixood_module.Error, match=r"first outside: -0.5 at channel 1, pixel \(4, 3\)"):
        s.detect(chw, layout="chw")
    chw[1, 3, 4] = np.nan
    with pytest.raises(pixood_module.Error, match="is not finite"):
        s.detect(chw, layout="chw")


def test_read_only_arrays_are_accepted(pixood_module, model):
    """np.asarray(PIL image) and np.frombuffer give read-only arrays; detect only reads, so they are taken as they are
    (they were refused with a generic TypeError)."""
    s = pixood_module.Model(str(model)).session(threads=1)
    img, _, _ = frame(6, 224, 112)
    ro = np.frombuffer(img.tobytes(), dtype=np.uint8).reshape(img.shape)
    assert not ro.flags.writeable
    assert np.array_equal(s.detect(ro).anomaly, s.detect(img).anomaly)
    f = (img.astype(np.float32) / 255)
    f.flags.writeable = False
    assert np.array_equal(s.detect(f).anomaly, s.detect(img).anomaly)
    p = np.ascontiguousarray(f.transpose(2, 0, 1))
    p.flags.writeable = False
    assert np.array_equal(s.detect(p, layout="chw").anomaly, s.detect(img).anomaly)
    scores, labels = np.zeros(4, np.float32), np.array([0, 1, 0, 1], np.uint8)
    scores.flags.writeable = labels.flags.writeable = False
    acc = pixood_module.metrics.PixelAccumulator()
    acc.add(scores, labels)


def test_thread_counts_are_bounded(pixood_module, model):
    """Issue 24: session(threads=100000) crashed in libgomp; 20 000 took 27 s. Bounded, the bound in the message."""
    m = pixood_module.Model(str(model))
    limit = pixood_module.max_threads()
    assert limit >= 64
    m.session(threads=limit).close()
    with pytest.raises(pixood_module.ArgumentError, match=rf"SessionOptions::threads: 100000 is outside 0..{limit}"):
        m.session(threads=100000)
    with pytest.raises(pixood_module.Error, match=rf"set_default_threads: {limit + 1} is outside 0..{limit}"):
        pixood_module.set_default_threads(limit + 1)
    with pytest.raises(TypeError):  # beyond a C int: nanobind refuses the conversion, nothing wraps
        m.session(threads=2 ** 40)


def test_folders_and_fifos_are_not_images(pixood_module, work):
    """A folder read as an image said "out of memory" / MemoryError; a FIFO blocked forever."""
    folder = work / "not_an_image.png"
    folder.mkdir(exist_ok=True)
    with pytest.raises(pixood_module.Error, match="is a folder, not a file"):
        pixood_module.load_rgb(str(folder))
    fifo = work / "pipe.png"
    if not fifo.exists():
        os.mkfifo(fifo)
    with pytest.raises(pixood_module.Error, match=r"is a FIFO \(named pipe\), not a regular file"):
        pixood_module.load_rgb(str(fifo))


def test_odd_files_are_refused_not_waited_for(pixood_module, model, tmp_path):
    """A FIFO given to load_rgb is refused without opening it for a blocking read (it used to hang); the Ray
    runner's listing names a FIFO or a symlink loop in a folder instead of skipping it."""
    from pixood._pixood import tools
    pixood = pixood_module
    fifo = tmp_path / "pipe.png"
    os.mkfifo(fifo)
    with pytest.raises(pixood.Error, match="is a FIFO"):
        pixood.load_rgb(str(fifo))
    folder = tmp_path / "in"
    (folder / "d").mkdir(parents=True)
    img, _, _ = frame(1, 40, 30)
    write_png(folder / "a.png", img)
    os.mkfifo(folder / "b.png")
    os.symlink(folder, folder / "d" / "up")
    with pytest.raises(pixood.Error, match=r"2 input\(s\) cannot be read: .*b.png: is a FIFO.*a symlink loop"):
        tools.list_inputs(str(folder), str(tmp_path / "out"), [".anomaly.npy"])


def test_truncated_model_is_error(pixood_module, model, work):
    bad = work / "truncated.pixood"
    bad.write_bytes(model.read_bytes()[:5000])
    with pytest.raises(pixood_module.Error) as e:
        pixood_module.Model(str(bad))
    assert "truncated.pixood" in str(e.value) and not isinstance(e.value, ValueError)


def rss_bytes():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096


def test_no_leak_over_1000_calls(pixood_module, model):
    """RSS after 1000 detect calls (result arrays taken and dropped) grows by less than 4 MiB; a leaked result
    would be 1000 x 32 KiB (the map) = 31 MiB."""
    s = pixood_module.Model(str(model)).session(threads=1, label=28)
    img, _, _ = frame(6, 128, 64)
    for _ in range(100):
        s.detect(img).anomaly.sum()
    gc.collect()
    before = rss_bytes()
    for _ in range(1000):
        r = s.detect(img)
        r.anomaly.sum()
        r.times
    del r
    gc.collect()
    grown = rss_bytes() - before
    assert grown < 4 << 20, f"RSS grew by {grown / 2**20:.1f} MiB over 1000 calls"


def test_threads_run_concurrently(pixood_module, model):
    """Two sessions of one Model in two Python threads compute at the same time: while one thread is inside long
    detect calls, the other completes whole short calls, and during those the long thread's own CPU clock (read
    from the short thread) advances. Serialised (the GIL held through a call, or a lock shared by the sessions),
    no short call could end inside a long one, or the long thread would be waiting (its CPU clock still) while
    the short one ran. Independent of the machine's load: on a busy machine both threads get less CPU, but the
    long one still gets some during a second of short calls. How much faster two threads are than one is a
    benchmark (`pixood bench --sessions 2`, docs/BENCHMARKS.md), not a test. The maps equal a serial run's."""
    m = pixood_module.Model(str(model))
    long_session, short_session = m.session(threads=1, label=1792), m.session(threads=1, label=112)
    big, _, _ = frame(7, 1792, 896)
    small, _, _ = frame(8, 224, 112)
    serial_big, serial_small = long_session.detect(big).anomaly, short_session.detect(small).anomaly
    assert np.ptp(serial_big) > 0.05 and np.ptp(serial_small) > 0.05, "degenerate maps"
    t = time.perf_counter()
    long_session.detect(big)
    repeat = max(1, round(1.0 / (time.perf_counter() - t)))  # about a second of long calls (0.6 s each here)
    long_calls, maps = [], []
    started = threading.Event()

    def long_work():
        started.set()
        for _ in range(repeat):
            t0 = time.perf_counter()
            maps.append(long_session.detect(big).anomaly)
            long_calls.append((t0, time.perf_counter()))

    worker = threading.Thread(target=long_work)
    worker.start()
    started.wait()
    long_cpu = time.pthread_getcpuclockid(worker.ident)
    short_calls = []  # (start, end, the long thread's CPU seconds during the call)
    while worker.is_alive():
        c0, t0 = time.clock_gettime(long_cpu), time.perf_counter()
        r = short_session.detect(small).anomaly
        t1 = time.perf_counter()
        try:
            c1 = time.clock_gettime(long_cpu)
        except OSError:  # the long thread ended during the call
            break
        short_calls.append((t0, t1, c1 - c0))
        assert np.array_equal(r, serial_small)
    worker.join()
    for r in maps:
        assert np.array_equal(r, serial_big)
    inside = [c for a, b, c in short_calls if any(s < a and b < e for s, e in long_calls)]
    together = sum(inside)
    assert len(inside) >= 5 and together > 0.02, (
        f"{len(inside)} of {len(short_calls)} short detect calls ended inside one of {len(long_calls)} long ones, "
        f"the long thread computing {together * 1e3:.1f} ms during them: the sessions were serialised (load "
        f"{os.getloadavg()[0]:.1f})")


def test_gil_released_during_detect(pixood_module, model):
    """Another Python thread runs while a thread is inside Session.detect (independent of the machine's load: with
    the GIL held through the call, no main-thread step could fall inside a call)."""
    s = pixood_module.Model(str(model)).session(threads=1, label=224)
    img, _, _ = frame(8, 448, 224)
    s.detect(img)
    calls = []

    def worker():
        for _ in range(5):
            t0 = time.perf_counter()
            s.detect(img)
            calls.append((t0, time.perf_counter()))
    t = threading.Thread(target=worker)
    t.start()
    stamps = []
    while t.is_alive():
        stamps.append(time.perf_counter())
    t.join()
    stamps = np.array(stamps)
    inside = sum(int(np.count_nonzero((stamps > a) & (stamps < b))) for a, b in calls)
    assert inside > 100, f"{inside} main-thread steps inside 5 detect calls: the GIL was not released"


def test_backbone_features(pixood_module, model, work):
    bb = work / "bb.safetensors"
    b = pixood_module.Backbone.load(str(bb), threads=1)
    assert b.info["patch"] == 14 and b.grid(56, 112) == (4, 8)
    x = np.random.default_rng(0).normal(size=(3, 56, 112)).astype(np.float32)
    f = b.extract(x, [0, 1])
    assert f.shape == (2, 4, 8, 64) and f.dtype == np.float32 and np.isfinite(f).all()
    assert np.array_equal(f, b.extract(x, [0, 1]))
    with pytest.raises(pixood_module.ArgumentError, match="float32"):
        b.extract(x.astype(np.float64), [0])
    with pytest.raises(pixood_module.Error):
        b.grid(5, 5)


def test_features_equal_cli(pixood_module, work):
    """pixood.features == `pixood features` (.npy, bit for bit) for the same backbone, image, label and taps; uint8
    input read as load_rgb reads the PNG (value / 255)."""
    bb = work / "bb.safetensors"
    rng = np.random.default_rng(3)
    img = rng.integers(0, 256, size=(70, 150, 3), dtype=np.uint8)
    png = work / "feat.png"
    write_png(png, img)
    for taps, rounding in (([], "paper"), ([0, 1], "original")):
        out = work / f"feat_{len(taps)}_{rounding}.npy"
        extra = ["--taps", ",".join(map(str, taps))] if taps else []
        cli("features", "--backbone", bb, "--image", png, "--size", "112", "--rounding", rounding, "--threads", "1",
            "--out", out, *extra)
        want = np.load(out)
        b = pixood_module.Backbone.load(str(bb), threads=1)
        got = pixood_module.features(b, img, 112, taps=taps, rounding=rounding)
        assert got.dtype == np.float32 and got.shape == want.shape
        assert np.array_equal(got, want), (taps, rounding)
        # float32 [0, 1] input gives the same as the uint8 it came from.
        assert np.array_equal(b.features((img / np.float32(255)).astype(np.float32), 112, taps, rounding), want)
    with pytest.raises(pixood_module.ArgumentError, match="rounding"):
        b.features(img, 112, [], "nearest")
    with pytest.raises(pixood_module.ArgumentError, match="label"):
        b.features(img, 0)

