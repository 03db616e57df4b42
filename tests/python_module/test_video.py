"""Session.detect_video against `pixood detect --input FILE --save-maps` on a video `pixood synth --video` wrote:
the same frames, times (frames.csv, 6 decimals) and maps (the .npy files, bit for bit); an early break stops the
run and frees the session; a missing or corrupt file raises pixood.Error (a corrupt one after its good frames);
live mode drops frames; HTTP and RTSP streams of the file give its frames."""
import csv
import http.server
import os
import select
import subprocess
import threading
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


def test_live_drops_frames_to_keep_up(pixood_module, work):
    """live=True on a source far faster than the detector (40 frames at 1000 frames/s): frames are dropped, the
    ones detected keep their source times, and stats counts every decoded frame as detected or dropped."""
    fast = work / "fast.mkv"
    cli("synth", "--out", work / "fast-world", "--frames", "40", "--width", "224", "--height", "112", "--video", fast,
        "--fps", "1000")
    # The fitted fixture model detects a 224x112 frame in 0.4 ms on an AMD EPYC core, faster than the 1 ms source:
    # a ViT-S-wide random model (12 ms there) keeps the premise on any CPU.
    slow = work / "live-vits.pixood"
    cli("random-model", "--arch", "dinov2_vits14", "--depth", "4", "--embed-dim", "384", "--heads", "6", "--mlp",
        "1536", "--classes", "19", "--prototypes", "100", "--size", "224", "--out", slow)
    s = pixood_module.Model(str(slow)).session(threads=1)
    frames = s.detect_video(str(fast), live=True)
    assert frames.stats is None
    got = [(t, r.anomaly.shape) for t, r in frames]
    st = frames.stats
    assert st["decoded"] == 40 and st["detected"] == len(got) and st["detected"] + st["dropped"] == 40
    assert st["dropped"] > 0 and st["skipped"] == 0
    times = [t for t, _ in got]
    assert times == sorted(times) and all(shape == (112, 224) for _, shape in got)
    assert all(abs(t * 1000 - round(t * 1000)) < 1e-6 for t in times)  # source times on the 1 ms grid
    # Without live every frame is detected.
    plain = s.detect_video(str(fast))
    assert len(list(plain)) == 40 and plain.stats["dropped"] == 0


class _Trickle(http.server.BaseHTTPRequestHandler):
    """Serves one file as a live source would: no length, in small paced pieces, HTTP/1.1 chunked (the end is the
    last, empty chunk). With `close`, no framing at all: the body ends when the connection drops, which FFmpeg
    reports as a read error (as from a camera unplugged mid-stream)."""
    protocol_version = "HTTP/1.1"
    data, piece, pause, close = b"", 2048, 0.002, False

    def do_GET(self):
        self.send_response(200)
        self.send_header("Content-Type", "video/x-matroska")
        if not self.close:
            self.send_header("Transfer-Encoding", "chunked")
        self.end_headers()
        for i in range(0, len(self.data), self.piece):
            part = self.data[i:i + self.piece]
            self.wfile.write(part if self.close else f"{len(part):x}\r\n".encode() + part + b"\r\n")
            self.wfile.flush()
            time.sleep(self.pause)
        if not self.close:
            self.wfile.write(b"0\r\n\r\n")
        self.close_connection = True

    def log_message(self, *args):
        pass


def test_http_stream_equals_the_file(pixood_module, model, work):
    """A network stream (an HTTP URL served here without a length, trickled as a camera would send it): the same
    frames, times and maps as the file, from Session.detect_video and from `pixood detect --input URL`; with
    live=True every decoded frame is detected or dropped. A connection dropped mid-stream: every frame received
    before it is yielded, then pixood.Error."""
    mkv = work / "stream.mkv"
    cli("synth", "--out", work / "stream-world", "--frames", "8", "--width", "224", "--height", "112", "--anomalies",
        "--video", mkv)
    _Trickle.data = mkv.read_bytes()
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _Trickle)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    url = f"http://127.0.0.1:{server.server_address[1]}/stream.mkv"
    try:
        s = pixood_module.Model(str(model)).session(threads=1)
        want = [(t, r.anomaly.copy()) for t, r in s.detect_video(str(mkv))]
        got = [(t, r.anomaly.copy()) for t, r in s.detect_video(url)]
        assert len(want) == 8 and [t for t, _ in got] == [t for t, _ in want]
        assert all(np.array_equal(a, b) for (_, a), (_, b) in zip(got, want))
        live = s.detect_video(url, live=True)
        n = len(list(live))
        assert live.stats["decoded"] == 8 and n == live.stats["detected"] and n + live.stats["dropped"] == 8
        out = work / "stream-cli"
        r = cli("detect", "--model", model, "--input", url, "--output", out, "--save-maps", "--threads", "1")
        with open(out / "frames.csv") as f:
            rows = list(csv.DictReader(f))
        assert [f"{t:.6f}" for t, _ in want] == [row["time_s"] for row in rows], r.stdout
        # Dropped: every frame received before the drop (those still in the decoder too), then the error.
        _Trickle.close = True
        dropped = []
        with pytest.raises(pixood_module.Error, match="read error .* after 8 good frame"):
            for t, r in s.detect_video(url):
                dropped.append(t)
        assert dropped == [t for t, _ in want]
    finally:
        _Trickle.close = False
        server.shutdown()


def test_rtsp_stream_equals_the_file(pixood_module, model, work):
    """A camera's RTSP stream (GStreamer's rtsp-server on loopback, tests/python_module/rtsp_server.py, sending a
    file's H.264 as RTP without re-encoding it): the same frames, times and maps as the file, from
    Session.detect_video and from `pixood detect --input rtsp://...`. The stream's first frame carries no
    timestamp (RTP has none before the sender's clock is known); it is placed one frame period before the next."""
    mkv = work / "rtsp.mkv"
    cli("synth", "--out", work / "rtsp-world", "--frames", "6", "--width", "224", "--height", "112", "--anomalies",
        "--video", mkv)
    script = os.path.join(os.path.dirname(os.path.abspath(__file__)), "rtsp_server.py")
    # Debian's python3 with python3-gi and gir1.2-gst-rtsp-server-1.0 (./run installs them), not the venv's.
    server = subprocess.Popen(["/usr/bin/python3", script, str(mkv)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True)
    try:
        ready, _, _ = select.select([server.stdout], [], [], 30)
        url = server.stdout.readline().strip() if ready else ""
        if not url.startswith("rtsp://"):
            server.kill()
            pytest.fail(f"the RTSP test server did not start: {server.stderr.read()}")
        s = pixood_module.Model(str(model)).session(threads=1)
        want = [(t, r.anomaly.copy()) for t, r in s.detect_video(str(mkv))]
        got = [(t, r.anomaly.copy()) for t, r in s.detect_video(url)]
        assert len(want) == 6 and len(got) == 6
        assert [t for t, _ in got] == pytest.approx([t for t, _ in want], abs=1e-9)
        assert all(np.array_equal(a, b) for (_, a), (_, b) in zip(got, want))
        rows, maps = cli_run(model, url, work / "rtsp-cli")
        assert [f"{t:.6f}" for t, _ in want] == [row["time_s"] for row in rows]
        assert all(np.array_equal(a, b) for a, (_, b) in zip(maps, want))
    finally:
        server.kill()
        server.wait()
