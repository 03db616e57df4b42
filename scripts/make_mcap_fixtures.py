#!/usr/bin/env python3
"""Writes the ROS 2 log fixtures under tests/fixtures/mcap/ and seeds tests/fuzz/corpus/fuzz_mcap/ and fuzz_cdr/.

PyPI packages: mcap, mcap-ros2-support, rosbags, numpy, pillow (scripts/requirements-reference.txt).

Every log is written by implementations independent of pixood: the MCAP container by `mcap` (and
`mcap-ros2-support`'s ROS 2 writer), the CDR message bytes by `mcap-ros2-support` or `rosbags` (the big-endian
ones), JPEG and PNG by Pillow. Each camera frame is also saved as a PNG (or the JPEG itself) under frames/, so a test
can detect the same picture from the log and from the image file. drive.json lists what the logs hold (topics,
counts, log times, header stamps in log time order), the expected answers of the reader tests.
"""
import argparse
import io
import json
import os
import pathlib
import shutil
import struct
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from script_deps import require  # noqa: E402
require(os.path.basename(__file__), "mcap>=1.1", "mcap_ros2>=0.5", "rosbags>=0.9", "numpy>=1.22", "PIL>=9")

import numpy as np  # noqa: E402
from PIL import Image as PILImage  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from mcap.writer import CompressionType, IndexType, Writer  # noqa: E402
from mcap_ros2.writer import Writer as Ros2Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent
T0 = 1_700_000_000_000_000_000  # ns: a ROS time
MS = 1_000_000
TS = get_typestore(Stores.ROS2_HUMBLE)
IMAGE, COMPRESSED, IMU = "sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage", "sensor_msgs/msg/Imu"
QOS = ("- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 2147483647\n"
       "    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n"
       "  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n"
       "  avoid_ros_namespace_conventions: false")


def msgdef(name):
    return TS.generate_msgdef(name, ros_version=2)[0]


def picture(w, h, seed):
    """A street-like frame: smooth gradients, a road band, a box: compressible, different per seed."""
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    img = np.zeros((h, w, 3))
    img[..., 0] = 60 + 120 * x / w + 20 * np.sin(seed + y / 3)
    img[..., 1] = 90 + 100 * y / h
    img[..., 2] = 180 - 90 * y / h + 10 * np.cos(seed * 0.7 + x / 4)
    img[h * 2 // 3:, :, :] = 70 + 10 * np.sin(x[h * 2 // 3:] / 5)[..., None]  # road
    bx = 4 + (seed * 5) % max(1, w - 12)
    img[h // 2: h // 2 + 6, bx: bx + 7] = [230, 40 + 20 * seed % 200, 30]  # an object
    return np.clip(img, 0, 255).astype(np.uint8)


def header(t, frame_id):
    s = t - 3 * MS  # the camera's stamp: before the log time
    return {"stamp": {"sec": s // 1_000_000_000, "nanosec": s % 1_000_000_000}, "frame_id": frame_id}


def ros_image(rgb, encoding, t, frame_id, pad=0):
    """sensor_msgs/Image fields of an [h, w, c] uint8 or [h, w] uint16 array in `encoding`, rows padded by `pad`."""
    h, w = rgb.shape[:2]
    if encoding in ("bgr8", "bgra8"):
        rgb = rgb[..., [2, 1, 0] + ([3] if rgb.shape[2] == 4 else [])]
    big = encoding == "mono16_be"
    if encoding.startswith("mono16"):
        rows = rgb.astype(">u2" if big else "<u2").view(np.uint8).reshape(h, w * 2)
        encoding = "mono16"
    else:
        rows = rgb.reshape(h, -1)
    rows = np.concatenate([rows, np.full((h, pad), 0xAB, np.uint8)], axis=1)
    return {"header": header(t, frame_id), "height": h, "width": w, "encoding": encoding,
            "is_bigendian": 1 if big else 0, "step": rows.shape[1], "data": rows.reshape(-1).tobytes()}


def jpeg(rgb):
    buf = io.BytesIO()
    PILImage.fromarray(rgb).save(buf, format="JPEG", quality=90)
    return buf.getvalue()


def png(arr):
    buf = io.BytesIO()
    if arr.dtype == np.uint16:
        PILImage.fromarray(arr).save(buf, format="PNG")  # mode I;16: a 16-bit gray PNG
    else:
        PILImage.fromarray(arr).save(buf, format="PNG")
    return buf.getvalue()


def rosbags_cdr(typename, fields, little_endian):
    """CDR bytes by rosbags (an implementation other than mcap-ros2-support's)."""
    t = TS.types
    h = fields["header"]
    hdr = t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](**h["stamp"]), frame_id=h["frame_id"])
    if typename == IMAGE:
        msg = t[IMAGE](header=hdr, height=fields["height"], width=fields["width"], encoding=fields["encoding"],
                       is_bigendian=fields["is_bigendian"], step=fields["step"],
                       data=np.frombuffer(fields["data"], np.uint8))
    else:
        msg = t[COMPRESSED](header=hdr, format=fields["format"], data=np.frombuffer(fields["data"], np.uint8))
    return bytes(TS.serialize_cdr(msg, typename, little_endian=little_endian))


def drive_messages(frames_dir):
    """The drive: (topic, type, log_time, publish_time, sequence, fields) in write order (log times out of order),
    with the frames saved under frames_dir and the expected listing."""
    msgs = []
    front_order = [0, 2, 1, 3, 5, 4]  # write order; log time k * 100 ms
    for seq, k in enumerate(front_order):
        t = T0 + k * 100 * MS
        rgb = picture(48, 32, k)
        (frames_dir / f"front_{k}.png").write_bytes(png(rgb))
        msgs.append(("/camera/front/image_raw", IMAGE, t, t - MS, seq, ros_image(rgb, "rgb8", t, "front", pad=8)))
    for k in range(3):
        t = T0 + (50 + 200 * k) * MS
        data = jpeg(picture(48, 32, 10 + k))
        (frames_dir / f"front_compressed_{k}.jpg").write_bytes(data)
        msgs.append(("/camera/front/image_raw/compressed", COMPRESSED, t, t - MS, k,
                     {"header": header(t, "front"), "format": "rgb8; jpeg compressed bgr8", "data": data}))
    for k in range(3):
        t = T0 + (30 + 250 * k) * MS
        rgb = picture(40, 24, 20 + k)
        (frames_dir / f"rear_{k}.png").write_bytes(png(rgb))
        msgs.append(("/camera/rear/image_raw", IMAGE, t, t, k, ros_image(rgb, "bgr8", t, "rear")))
    for k in range(12):
        t = T0 + (12 * 50 - 50 * k) * MS  # written newest first
        msgs.append(("/imu", IMU, t, t, k, {"header": header(t, "imu"), "orientation": {"x": 0.0, "y": 0.0, "z": 0.0,
                     "w": 1.0}, "orientation_covariance": [0.0] * 9, "angular_velocity": {"x": 0.1 * k, "y": 0.0,
                     "z": 0.0}, "angular_velocity_covariance": [0.0] * 9, "linear_acceleration": {"x": 0.0,
                     "y": 0.0, "z": 9.8}, "linear_acceleration_covariance": [0.0] * 9}))
    return msgs


def expected_listing(msgs):
    topics = {}
    for topic, typ, t, pub, seq, f in msgs:
        e = topics.setdefault(topic, {"type": typ, "log_times": [], "stamps": [], "publish_times": [],
                                      "sequences": []})
        e["log_times"].append(t)
        st = f["header"]["stamp"]
        e["stamps"].append(st["sec"] * 1_000_000_000 + st["nanosec"])
        e["publish_times"].append(pub)
        e["sequences"].append(seq)
    for e in topics.values():  # in log time order, as a reader delivers them
        order = sorted(range(len(e["log_times"])), key=lambda i: e["log_times"][i])
        for key in ("log_times", "stamps", "publish_times", "sequences"):
            e[key] = [e[key][i] for i in order]
        e["messages"] = len(order)
    return topics


def write_ros2(path, msgs, compression, chunk_size):
    """Through mcap-ros2-support's writer (its own CDR encoder)."""
    with open(path, "wb") as f:
        w = Ros2Writer(f, chunk_size=chunk_size, compression=compression)
        schemas = {}
        for topic, typ, t, pub, seq, fields in msgs:
            if typ not in schemas:
                schemas[typ] = w.register_msgdef(typ, msgdef(typ))
            w.write_message(topic, schemas[typ], fields, log_time=t, publish_time=pub, sequence=seq)
        w.finish()


def write_raw(path, msgs, big_endian_topics=(), **writer_args):
    """Through mcap's plain writer, CDR by rosbags; writer_args choose chunking, compression and indexes."""
    with open(path, "wb") as f:
        w = Writer(f, **writer_args)
        w.start(profile="ros2", library="make_mcap_fixtures")
        schemas, channels = {}, {}
        for topic, typ, t, pub, seq, fields in msgs:
            if typ not in schemas:
                schemas[typ] = w.register_schema(typ, "ros2msg", msgdef(typ).encode())
            if topic not in channels:
                channels[topic] = w.register_channel(topic, "cdr", schemas[typ],
                                                     {"offered_qos_profiles": QOS})
            if typ == IMU:
                continue  # drive variants keep the camera topics only
            data = rosbags_cdr(typ, fields, little_endian=topic not in big_endian_topics)
            w.add_message(channels[topic], log_time=t, data=data, publish_time=pub, sequence=seq)
        w.finish()


def encodings(frames_dir):
    """One message per encoding (32x20), the reference picture of each under frames/enc_*.png."""
    rgb = picture(32, 20, 7)
    rgba = np.concatenate([rgb, (np.arange(32 * 20) % 256).astype(np.uint8).reshape(20, 32, 1)], axis=2)
    gray = rgb[..., 1].copy()
    gray16 = (gray.astype(np.uint16) * 257 + np.arange(32, dtype=np.uint16)[None, :] * 3)
    cases = [("rgb8", rgb, 0), ("bgr8", rgb, 4), ("rgba8", rgba, 0), ("bgra8", rgba, 0), ("mono8", gray, 3),
             ("mono16", gray16, 0), ("mono16_be", gray16, 2)]
    msgs = []
    for i, (enc, arr, pad) in enumerate(cases):
        t = T0 + i * 10 * MS
        (frames_dir / f"enc_{enc}.png").write_bytes(png(arr))
        msgs.append((f"/enc/{enc}", IMAGE, t, t, 0, ros_image(arr, enc, t, "enc", pad=pad)))
    t = T0 + 100 * MS
    data = png(rgb)
    (frames_dir / "enc_png.png").write_bytes(data)
    msgs.append(("/enc/png", COMPRESSED, t, t, 0, {"header": header(t, "enc"), "format": "png", "data": data}))
    depth = (np.arange(32 * 20, dtype=np.uint16) * 7).reshape(20, 32)
    rows = depth.astype("<u2").view(np.uint8).reshape(20, 64)
    msgs.append(("/depth/image_raw", IMAGE, T0 + 110 * MS, T0 + 110 * MS, 0,
                 {"header": header(T0 + 110 * MS, "depth"), "height": 20, "width": 32, "encoding": "16UC1",
                  "is_bigendian": 0, "step": 64, "data": rows.tobytes()}))
    return msgs


def records(data):
    """(offset, opcode) of the top-level records after the magic (up to the footer)."""
    pos = 8
    while pos + 9 <= len(data):
        op, n = struct.unpack_from("<BQ", data, pos)
        yield pos, op
        if op == 0x02:
            return
        pos += 9 + n


def chunk_offsets(path):
    with open(path, "rb") as f:
        return sorted(ci.chunk_start_offset for ci in make_reader(f).get_summary().chunk_indexes)


def bad_logs(out):
    """Small damaged logs: each has one defect of its kind (the tests name what they must say)."""
    base = [("/cam", IMAGE, T0 + k * 100 * MS, T0 + k * 100 * MS, k, ros_image(picture(16, 8, k), "rgb8",
             T0 + k * 100 * MS, "cam")) for k in range(3)]
    plain = dict(chunk_size=256, compression=CompressionType.NONE)
    write_raw(out / "base.mcap", base, chunk_size=256, compression=CompressionType.ZSTD)
    data = (out / "base.mcap").read_bytes()
    offsets = chunk_offsets(out / "base.mcap")
    # Cut inside the third chunk: no footer, so a scan reads the first two messages.
    (out / "truncated.mcap").write_bytes(data[: offsets[2] + 40])
    # The chunk's compression renamed (same length: the file stays well formed).
    p = data.find(b"zstd", offsets[1])
    (out / "compression.mcap").write_bytes(data[:p] + b"brot" + data[p + 4:])
    # A pixel flipped inside the second (uncompressed) chunk: its CRC no longer matches.
    write_raw(out / "crc.mcap", base, **plain)
    d = bytearray((out / "crc.mcap").read_bytes())
    d[chunk_offsets(out / "crc.mcap")[1] + 200] ^= 0x01
    (out / "crc.mcap").write_bytes(bytes(d))
    # An unchunked log whose last message declares more bytes than the file holds.
    write_raw(out / "past_eof.mcap", base, use_chunking=False)
    d = bytearray((out / "past_eof.mcap").read_bytes())
    record = [pos for pos, op in records(d) if op == 0x05][-1]
    d[record + 1: record + 9] = struct.pack("<Q", 1 << 40)
    (out / "past_eof.mcap").write_bytes(bytes(d))
    # A topic in another serialization (schema encoding protobuf).
    with open(out / "schema_encoding.mcap", "wb") as f:
        w = Writer(f)
        w.start(profile="", library="make_mcap_fixtures")
        s = w.register_schema("foxglove.RawImage", "protobuf", b"\x0a\x00")
        c = w.register_channel("/cam", "protobuf", s)
        w.add_message(c, log_time=T0, data=b"\x08\x01", publish_time=T0)
        w.finish()
    # An Image whose data sequence claims more bytes than the message holds.
    m = rosbags_cdr(IMAGE, base[0][5], little_endian=True)
    n = len(base[0][5]["data"])
    at = m.rfind(struct.pack("<I", n))
    m = m[:at] + struct.pack("<I", n + 1000) + m[at + 4:]
    with open(out / "bad_cdr.mcap", "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="make_mcap_fixtures")
        s = w.register_schema(IMAGE, "ros2msg", msgdef(IMAGE).encode())
        c = w.register_channel("/cam", "cdr", s)
        w.add_message(c, log_time=T0, data=m, publish_time=T0)
        w.finish()
    return base


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=str(ROOT / "tests/fixtures/mcap"))
    ap.add_argument("--corpus", default=str(ROOT / "tests/fuzz/corpus"))
    args = ap.parse_args()
    out = pathlib.Path(args.out)
    frames = out / "frames"
    for d in (frames, out / "bad"):
        shutil.rmtree(d, ignore_errors=True)
        d.mkdir(parents=True)
    msgs = drive_messages(frames)
    write_ros2(out / "drive.mcap", msgs, CompressionType.ZSTD, chunk_size=4096)
    cams = [m for m in msgs if m[1] != IMU]
    write_raw(out / "drive_lz4.mcap", cams, big_endian_topics={"/camera/rear/image_raw"}, chunk_size=4096,
              compression=CompressionType.LZ4)
    write_raw(out / "drive_plain.mcap", cams, chunk_size=4096, compression=CompressionType.NONE,
              index_types=IndexType.NONE, repeat_channels=False, repeat_schemas=False, use_statistics=False,
              use_summary_offsets=False, enable_data_crcs=True)
    enc = encodings(frames)
    write_raw(out / "encodings.mcap", enc, big_endian_topics={"/enc/mono16_be", "/enc/bgr8"}, use_chunking=False)
    base = bad_logs(out / "bad")
    listing = {"drive": expected_listing(msgs), "cameras": expected_listing(cams),
               "encodings": expected_listing(enc), "base": expected_listing(base), "t0": T0}
    (out / "drive.json").write_text(json.dumps(listing, indent=1, sort_keys=True) + "\n")
    # Fuzz seeds: the small logs whole, and single CDR messages.
    corpus = pathlib.Path(args.corpus)
    for name in ("fuzz_mcap", "fuzz_cdr"):
        shutil.rmtree(corpus / name, ignore_errors=True)
        (corpus / name).mkdir(parents=True)
    for p in sorted((out / "bad").glob("*.mcap")) + [out / "encodings.mcap"]:
        shutil.copy(p, corpus / "fuzz_mcap" / p.name)
    for i, (topic, typ, t, pub, seq, fields) in enumerate(enc):
        kind = b"\x00" if typ == IMAGE else b"\x01"  # fuzz_cdr's first byte picks the message type
        (corpus / "fuzz_cdr" / f"{topic.strip('/').replace('/', '_')}.cdr").write_bytes(
            kind + rosbags_cdr(typ, fields, little_endian=i % 2 == 0))
    print(f"wrote {out} and the fuzz seeds under {corpus}")


if __name__ == "__main__":
    main()
