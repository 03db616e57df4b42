"""Minimal PNG writer (8-bit RGB or gray) for the test fixtures: no imaging library in the venv."""
import struct
import zlib

import numpy as np


def write_png(path, array):
    a = np.ascontiguousarray(array, dtype=np.uint8)
    h, w = a.shape[:2]
    color = 2 if a.ndim == 3 else 0
    raw = b"".join(b"\x00" + a[y].tobytes() for y in range(h))

    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", w, h, 8, color, 0, 0, 0)
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))


def scene(width, height, seed):
    """A street-like RGB frame with texture and its label map: road (0) the bottom half, building (1) the top left
    and sky (2) the top right quarter -- regions that hold whole patches even on an 8x4 or 7x3 patch grid, so a
    small fit gives non-trivial scores."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float32)
    v, u = yy / height, xx / width
    label = np.where(v >= 0.5, 0, np.where(u < 0.5, 1, 2)).astype(np.uint8)
    base = np.array([[110, 110, 115], [150, 90, 70], [120, 170, 230]], np.float32)[label]
    tex = 25 * np.sin(xx[..., None] * (0.05 + 0.1 * rng.random(3)) + yy[..., None] * 0.07 * rng.random(3))
    noise = rng.normal(0, 12, (height, width, 3))
    img = np.clip(base + tex + noise, 0, 255).astype(np.uint8)
    return img, label


def read_png_rgb(path):
    """Reads back an 8-bit RGB PNG written by write_png (one IDAT, filter 0 on every row) as [H, W, 3] float32."""
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, w, h = 8, b"", 0, 0
    while pos < len(data):
        n = struct.unpack(">I", data[pos:pos + 4])[0]
        tag, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]
        if tag == b"IHDR":
            w, h, depth, color = struct.unpack(">IIBB", body[:10])
            assert depth == 8 and color == 2, "only 8-bit RGB"
        elif tag == b"IDAT":
            idat += body
        pos += 12 + n
    rows = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(h, 1 + 3 * w)
    assert (rows[:, 0] == 0).all(), "only filter 0"
    return rows[:, 1:].reshape(h, w, 3).astype(np.float32)
