"""Session.detect_video against `pixood detect --input FILE --save-maps` on a video `pixood synth --video` wrote:
the same frames, times (frames.csv, 6 decimals) and maps (the .npy files, bit for bit); an early break stops the
run and frees the session; a missing or corrupt file raises pixood.Error (a corrupt one after its good frames)."""
import csv
import time

import numpy as np
import pytest

from conftest import cli, frame


def cli_run(model, video, out):
    cli("detect", "--model", model, "--input", video, "--output", out, "--save-maps", "--threads", "1")
    with open(out / "frames.csv") as f:
        rows = list(csv.DictReader(f))
    return rows, [np.load(out / f"frame_{int(r['index']):06d}_{float(r['time_s']):.3f}s.anomaly.npy") for r in rows]


def test_detect_video_equals_cli(pixood_module, model, drive, work):
    rows, maps = cli_run(model, drive[0], work / "video-cli")
    assert len(rows) == 6
    s = pixood_module.Model(str(model)).session(threads=1)
    got = list(s.detect_video(str(drive[0])))
    assert len(got) == len(rows)
    for (t, r), row, ref in zip(got, rows, maps):
        assert isinstance(t, float) and f"{t:.6f}" == row["time_s"]
        assert isinstance(r, pixood_module.Detection) and r.anomaly.dtype == np.float32
        assert np.array_equal(r.anomaly, ref), f"t={t}: max|diff| {np.abs(r.anomaly - ref).max()}"
    assert [t for t, _ in got] == sorted(t for t, _ in got) and got[1][0] > got[0][0]
    assert maps[0].std() > 1e-3, "degenerate reference map"
    # every=2: frames 0, 2, 4 of the same run.
    got2 = list(s.detect_video(str(drive[0]), every=2))
    assert [f"{t:.6f}" for t, _ in got2] == [r["time_s"] for r in rows[::2]]
    assert all(np.array_equal(r.anomaly, ref) for (_, r), ref in zip(got2, maps[::2]))


def test_early_break_stops_the_run(pixood_module, model, drive):
    s = pixood_module.Model(str(model)).session(threads=1)
    img, _, _ = frame(2, 224, 112)
    start = time.monotonic()
    frames = s.detect_video(str(drive[1]))
    for i, (t, r) in enumerate(frames):
        with pytest.raises(pixood_module.ArgumentError, match="detect_video"):
            s.detect(img)  # the session is busy in the video's thread
        if i == 2:
            break
    assert frames.running
    frames.close()  # joins the detector thread, which joins its decoder (blocked on a full queue of 30 frames)
    assert not frames.running and list(frames) == []
    assert s.detect(img).anomaly.shape == (112, 224)  # the session is free again
    # Leaving a loop over a temporary (no close()) stops it as well, and closing the session stops a run.
    for t, r in s.detect_video(str(drive[1])):
        break
    assert s.detect(img).anomaly.shape == (112, 224)
    frames = s.detect_video(str(drive[1]))
    next(frames)
    s.close()
    assert list(frames) == [] and s.closed
    assert time.monotonic() - start < 60


def test_missing_file_raises(pixood_module, model, work):
    s = pixood_module.Model(str(model)).session(threads=1)
    missing = str(work / "no-such-drive.mp4")
    with pytest.raises(pixood_module.Error, match="no-such-drive.mp4"):
        for _ in s.detect_video(missing):
            pass
    with pytest.raises(pixood_module.ArgumentError, match="every"):
        s.detect_video(missing, every=0)
    img, _, _ = frame(2, 224, 112)
    assert s.detect(img).anomaly.shape == (112, 224)  # usable after the failure


def test_corrupt_file_raises_after_the_good_frames(pixood_module, model, drive, work):
    data = bytearray(drive[1].read_bytes())
    for i in range(len(data) * 6 // 10, len(data) * 8 // 10):
        data[i] = (i * 97) & 0xFF
    bad = work / "bad.mp4"
    bad.write_bytes(bytes(data))
    s = pixood_module.Model(str(model)).session(threads=1)
    seen = []
    with pytest.raises(pixood_module.Error, match="bad.mp4") as e:
        for t, r in s.detect_video(str(bad)):
            seen.append(t)
    assert 2 <= len(seen) < 30, e.value  # the C++ test corrupts the same way (tests/unit/video_test.cpp)
    assert f"{len(seen)} frame(s) before it" in str(e.value)
