"""ROS 2 logs (docs/robot-logs.md) against an implementation independent of pixood: the output log of
`pixood detect --input LOG.mcap --out-mcap` read back by PyPI `mcap` (chunk CRCs checked) and
`mcap-ros2-support` (CDR decoding): topics, schemas, message counts, header stamps and log times equal to the
input's, the decoded 32FC1 maps equal to the .npy maps the same run wrote; Session.detect_mcap yielding the same
maps; pixood.McapWriter's logs read back by both readers. The input logs are tests/fixtures/mcap (written by the same
independent packages: scripts/make_mcap_fixtures.py)."""
import json
import os

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

from conftest import ROOT, cli

FIX = os.path.join(ROOT, "tests", "fixtures", "mcap")
DRIVE = os.path.join(FIX, "drive.mcap")
TOPICS = ["/camera/front/image_raw", "/camera/rear/image_raw", "/camera/front/image_raw/compressed"]
with open(os.path.join(FIX, "drive.json")) as f:
    EXPECTED = json.load(f)


def stem(t):
    return f"{t // 1_000_000_000}.{t % 1_000_000_000:09d}"


def decoded(path, topics=None):
    """(channel topic, schema, message, decoded ROS message) in log time order, by the independent readers."""
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()], validate_crcs=True)
        return list(reader.iter_decoded_messages(topics=topics, log_time_order=True))


@pytest.fixture(scope="module")
def log_run(model, work):
    out, log = work / "mcap-out", work / "mcap-out.mcap"
    cli("detect", "--model", model, "--input", DRIVE, *sum((["--topic", t] for t in TOPICS), []), "--out", out,
        "--out-mcap", log, "--copy-topics", "--threads", "1")
    return out, log


def test_output_log_read_by_the_mcap_package(log_run):
    out, log = log_run
    with open(log, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert reader.get_header().profile == "ros2"
    channels = {c.topic: c for c in summary.channels.values()}
    for t in TOPICS:
        for suffix, schema in (("/anomaly", "sensor_msgs/msg/Image"), ("/overlay", "sensor_msgs/msg/CompressedImage")):
            c = channels[t + suffix]
            assert c.message_encoding == "cdr" and "offered_qos_profiles" in c.metadata
            s = summary.schemas[c.schema_id]
            assert (s.name, s.encoding) == (schema, "ros2msg")
            assert summary.statistics.channel_message_counts[c.id] == EXPECTED["drive"][t]["messages"]
    # --copy-topics: the input's topics too, with their own schemas and counts.
    assert summary.statistics.channel_message_counts[channels["/imu"].id] == EXPECTED["drive"]["/imu"]["messages"]
    assert summary.schemas[channels["/imu"].schema_id].name == "sensor_msgs/msg/Imu"
    assert summary.chunk_indexes and all(ci.compression == "zstd" for ci in summary.chunk_indexes)
    # A linear read with every CRC checked (chunks and the data section) finds the same records.
    with open(log, "rb") as f:
        assert sum(1 for _ in StreamReader(f, validate_crcs=True).records) > 0
    for t in TOPICS:
        want = EXPECTED["drive"][t]
        maps = decoded(log, [t + "/anomaly"])
        overlays = decoded(log, [t + "/overlay"])
        assert [m.log_time for _, _, m, _ in maps] == want["log_times"]
        assert [m.publish_time for _, _, m, _ in maps] == want["publish_times"]
        assert [m.sequence for _, _, m, _ in maps] == want["sequences"]
        for k, ((_, _, m, msg), (_, _, _, ov)) in enumerate(zip(maps, overlays)):
            for header in (msg.header, ov.header):
                assert header.stamp.sec * 1_000_000_000 + header.stamp.nanosec == want["stamps"][k]
            assert msg.header.frame_id == ("rear" if "rear" in t else "front")
            assert (msg.encoding, msg.is_bigendian, msg.step) == ("32FC1", 0, 4 * msg.width)
            got = np.frombuffer(bytes(msg.data), "<f4").reshape(msg.height, msg.width)
            ref = np.load(out / t.strip("/") / f"{stem(m.log_time)}.anomaly.npy")
            assert np.array_equal(got, ref), f"{t} message {k}"
            assert ref.std() > 1e-4, "degenerate reference map"
            assert ov.format == "png"
            assert bytes(ov.data) == (out / t.strip("/") / f"{stem(m.log_time)}.overlay.png").read_bytes()


def test_detect_mcap_equals_the_cli(pixood_module, model, log_run):
    out, _ = log_run
    s = pixood_module.Model(str(model)).session(threads=1)
    frames = s.detect_mcap(DRIVE, topic=TOPICS)
    got = list(frames)
    assert len(got) == 12 and frames.stats["detected"] == 12 and frames.stats["indexed"]
    assert [t for t, _, _ in got] == sorted(t for t, _, _ in got)
    for t, topic, d in got:
        assert isinstance(t, int) and isinstance(d, pixood_module.Detection)
        assert np.array_equal(d.anomaly, np.load(out / topic.strip("/") / f"{stem(t)}.anomaly.npy")), topic
    # The same window and step as the CLI's --start 0.1 --end ... --every 2.
    few = [(t, topic) for t, topic, _ in s.detect_mcap(DRIVE, topic="/camera/front/image_raw", start=0.1,
                                                        end="1700000000.45", every=2)]
    t0 = EXPECTED["t0"]
    assert [(t - t0) // 1_000_000 for t, _ in few] == [100, 300]
    # The session is busy while an iteration runs, free after it is left.
    it = s.detect_mcap(DRIVE, topic=TOPICS)
    next(it)
    with pytest.raises(pixood_module.ArgumentError, match="running detect_mcap"):
        s.detect(np.zeros((8, 8, 3), np.uint8))
    it.close()
    s.detect(np.zeros((8, 8, 3), np.uint8))


def test_detect_mcap_errors(pixood_module, model):
    s = pixood_module.Model(str(model)).session(threads=1)
    with pytest.raises(pixood_module.Error, match="no topic '/nope'; the image topics of this log are"):
        list(s.detect_mcap(DRIVE, topic="/nope"))
    with pytest.raises(pixood_module.ArgumentError, match="every: 0 is not a positive number"):
        s.detect_mcap(DRIVE, topic=TOPICS[0], every=0)
    with pytest.raises(pixood_module.ArgumentError, match="topic: a topic name or a list of them"):
        s.detect_mcap(DRIVE, topic=3)
    # Damage after the good messages: they come first, then the error naming the offset.
    got = []
    with pytest.raises(pixood_module.Error, match="truncated.mcap: Chunk record at offset 1265"):
        for t, _, _ in s.detect_mcap(os.path.join(FIX, "bad", "truncated.mcap"), topic="/cam"):
            got.append(t)
    assert len(got) == 2
    frames = s.detect_mcap(os.path.join(FIX, "bad", "crc.mcap"), topic="/cam", keep_going=True)
    assert len(list(frames)) == 2 and "CRC mismatch" in frames.stats["skipped"][0]


def test_mcap_writer_read_by_both_readers(pixood_module, model, work):
    path = work / "written.mcap"
    rng = np.random.default_rng(3)
    rgb = rng.integers(0, 255, (24, 40, 3), dtype=np.uint8)
    amap = rng.random((24, 40), dtype=np.float32)
    with pixood_module.McapWriter(str(path)) as w:
        for k in range(3):
            w.write_image("/cam", 1_000 + k, rgb[:, ::-1] if k == 1 else rgb, stamp=500 + k, frame_id="cam")
            w.write_image("/cam/anomaly", 1_000 + k, amap)
        w.write_compressed_image("/cam/png", 2_000, (work / "mcap-out" / "camera/rear/image_raw" /
                                                       f"{stem(EXPECTED['drive']['/camera/rear/image_raw']['log_times'][0])}.overlay.png").read_bytes())
        assert w.messages == 7
    msgs = decoded(path)
    assert [(c.topic, m.log_time) for _, c, m, _ in msgs][:2] == [("/cam", 1000), ("/cam/anomaly", 1000)]
    cams = [(m, d) for _, c, m, d in msgs if c.topic == "/cam"]
    for k, (m, d) in enumerate(cams):
        assert (d.encoding, d.width, d.height, d.step, d.header.frame_id) == ("rgb8", 40, 24, 120, "cam")
        assert d.header.stamp.nanosec == 500 + k and m.sequence == k
        want = rgb[:, ::-1] if k == 1 else rgb
        assert np.array_equal(np.frombuffer(bytes(d.data), np.uint8).reshape(24, 40, 3), want)
    a = [d for _, c, _, d in msgs if c.topic == "/cam/anomaly"][0]
    assert a.encoding == "32FC1" and np.array_equal(np.frombuffer(bytes(a.data), "<f4").reshape(24, 40), amap)
    # pixood reads its own log: the rgb8 frames detect as the arrays themselves.
    s = pixood_module.Model(str(model)).session(threads=1)
    got = list(s.detect_mcap(str(path), topic="/cam"))
    assert len(got) == 3
    for (_, _, d), k in zip(got, range(3)):
        assert np.array_equal(d.anomaly, s.detect(np.ascontiguousarray(rgb[:, ::-1] if k == 1 else rgb)).anomaly)
    # A with block that raises leaves no file.
    with pytest.raises(RuntimeError):
        with pixood_module.McapWriter(str(work / "never.mcap")) as w:
            w.write_image("/cam", 1, rgb)
            raise RuntimeError("stop")
    assert not (work / "never.mcap").exists()
    with pytest.raises(pixood_module.ArgumentError, match="image: float32"):
        pixood_module.McapWriter(str(work / "x.mcap")).write_image("/x", 1, np.zeros((2, 2), np.int64))
