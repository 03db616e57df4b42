#!/usr/bin/env python3
"""Writes the image decoder fixtures under tests/fixtures/images/ and seeds tests/fuzz/corpus/fuzz_image/.

PyPI packages: numpy, pillow.

PNGs come from the small encoder below (every colour type and bit depth, all five row filters, Adam7, gAMA, tRNS),
so their reference samples are the arrays that were encoded; Pillow re-decodes each one it can read as a check of
that encoder. JPEGs are encoded by Pillow and their reference is Pillow's decode. Each good image `<name>.<ext>` has
its expected samples in `<name>.npy`, [height, width, channels], uint8 (8-bit) or uint16 (16-bit). The broken files
(truncated, corrupt, zero-size, oversized, not an image) have no reference; the tests assert their error messages.
"""
import argparse
import io
import pathlib
import shutil
import struct
import zlib

import os
import sys
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from script_deps import require  # noqa: E402
require(os.path.basename(__file__), "numpy>=1.22", "PIL>=9")

import numpy as np
from PIL import Image

ADAM7 = [(0, 0, 8, 8), (4, 0, 8, 8), (0, 4, 4, 8), (2, 0, 4, 4), (0, 2, 2, 4), (1, 0, 2, 2), (0, 1, 1, 2)]
CHANNELS = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}


def chunk(kind, data):
    body = kind + data
    return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)


def pack_row(row, depth):
    """row: [W, C] ints -> bytes, MSB first for sub-byte depths."""
    flat = row.reshape(-1).astype(np.uint32)
    if depth == 16:
        return flat.astype(">u2").tobytes()
    if depth == 8:
        return flat.astype(np.uint8).tobytes()
    per = 8 // depth
    out = bytearray((len(flat) + per - 1) // per)
    for i, v in enumerate(flat):
        out[i // per] |= int(v) << (8 - depth * (i % per + 1))
    return bytes(out)


def paeth(a, b, c):
    p = a + b - c
    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
    return a if pa <= pb and pa <= pc else (b if pb <= pc else c)


def filter_row(kind, cur, prev, bpp):
    out = bytearray([kind])
    for i, x in enumerate(cur):
        a = cur[i - bpp] if i >= bpp else 0
        b = prev[i]
        c = prev[i - bpp] if i >= bpp else 0
        pred = [0, a, b, (a + b) // 2, paeth(a, b, c)][kind]
        out.append((x - pred) & 0xFF)
    return bytes(out)


def scanlines(img, depth, channels):
    bpp = max(1, channels * depth // 8)
    data = bytearray()
    for y, row in enumerate(img):
        cur = pack_row(row, depth)
        prev = pack_row(img[y - 1], depth) if y > 0 else bytes(len(cur))
        data += filter_row(y % 5, cur, prev, bpp)  # cycle through all five filter types
    return bytes(data)


def encode_png(img, color, depth, interlace=False, palette=None, trns=None, pre_chunks=()):
    h, w, c = img.shape
    assert c == CHANNELS[color]
    raw = b""
    if interlace:
        for x0, y0, dx, dy in ADAM7:
            sub = img[y0::dy, x0::dx]
            if sub.shape[0] and sub.shape[1]:
                raw += scanlines(sub, depth, c)
    else:
        raw = scanlines(img, depth, c)
    out = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, depth, color, 0, 0, int(interlace)))
    for kind, data in pre_chunks:
        out += chunk(kind, data)
    if palette is not None:
        out += chunk(b"PLTE", palette.astype(np.uint8).tobytes())
    if trns is not None:
        out += chunk(b"tRNS", trns)
    comp = zlib.compress(raw, 9)
    half = len(comp) // 2  # two IDAT chunks, so the decoder must join them
    return out + chunk(b"IDAT", comp[:half]) + chunk(b"IDAT", comp[half:]) + chunk(b"IEND", b"")


def header_only_png(width, height, color=0, depth=8, idat=b""):
    out = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, depth, color, 0, 0, 0))
    return out + chunk(b"IDAT", idat or zlib.compress(b"\0" * 64)) + chunk(b"IEND", b"")


def pillow_samples(data):
    im = Image.open(io.BytesIO(data))
    im.load()
    return np.array(im)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    root = pathlib.Path(__file__).resolve().parent.parent
    ap.add_argument("--out", type=pathlib.Path, default=root / "tests/fixtures/images")
    ap.add_argument("--corpus", type=pathlib.Path, default=root / "tests/fuzz/corpus/fuzz_image")
    args = ap.parse_args()
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(7)
    H, W = 7, 13  # odd sizes: sub-byte rows end mid-byte, Adam7 passes are uneven

    def rand(c, depth):
        return rng.integers(0, 1 << depth, size=(H, W, c), dtype=np.int64)

    good = {}  # name -> (file bytes, expected samples, ext)

    def png(name, img, color, depth, expected=None, check_pillow=True, pillow_mode=None, **kw):
        data = encode_png(img, color, depth, **kw)
        exp = img if expected is None else expected
        exp = exp.astype(np.uint16 if depth == 16 else np.uint8)
        if check_pillow:
            im = Image.open(io.BytesIO(data))
            pil = np.array(im.convert(pillow_mode) if pillow_mode else im).reshape(exp.shape)
            assert np.array_equal(pil.astype(np.int64), exp.astype(np.int64)), name
        good[name] = (data, exp, "png")

    png("rgb8", rand(3, 8), 2, 8)
    png("rgba8", rand(4, 8), 6, 8)
    png("gray8", rand(1, 8), 0, 8)
    png("gray_alpha8", rand(2, 8), 4, 8)
    png("gray16", rand(1, 16), 0, 16)
    png("rgb16", rand(3, 16), 2, 16, check_pillow=False)  # Pillow reduces 16-bit RGB to 8 bits
    png("rgba16", rand(4, 16), 6, 16, check_pillow=False)
    png("gray_alpha16", rand(2, 16), 4, 16, check_pillow=False)
    for depth, scale in ((1, 255), (2, 0x55), (4, 0x11)):  # sub-byte gray is scaled to 8 bits, as Pillow does
        g = rand(1, depth)
        png(f"gray{depth}", g, 0, depth, expected=g * scale, check_pillow=depth != 1)
    pal = rng.integers(0, 256, size=(16, 3))
    idx = rng.integers(0, 16, size=(H, W, 1))
    png("palette8", idx, 3, 8, expected=pal[idx[..., 0]], palette=pal, pillow_mode="RGB")
    alpha = rng.integers(0, 256, size=16)
    rgba = np.concatenate([pal[idx[..., 0]], alpha[idx[..., 0]][..., None]], axis=-1)
    png("palette4_trns", idx, 3, 4, expected=rgba, palette=pal, trns=alpha.astype(np.uint8).tobytes(),
        pillow_mode="RGBA")
    # gAMA 0.2: a decoder that corrected gamma would change every sample.
    png("gama", rand(3, 8), 2, 8, pre_chunks=[(b"gAMA", struct.pack(">I", 20000))])
    png("interlaced_rgb8", rand(3, 8), 2, 8, interlace=True)
    png("interlaced_gray16", rand(1, 16), 0, 16, interlace=True)
    g = rand(1, 2)
    png("interlaced_gray2", g, 0, 2, expected=g * 0x55, interlace=True)

    y, x = np.mgrid[0:24, 0:32]
    photo = np.stack([x * 8, y * 10, (x + y) * 4 + 20], axis=-1).clip(0, 255).astype(np.uint8)
    photo[8:14, 10:20] = [250, 20, 30]  # a sharp block so the chroma subsampling matters
    for name, kw, im in (
        ("photo420", dict(quality=90, subsampling=2), Image.fromarray(photo)),
        ("photo444", dict(quality=95, subsampling=0), Image.fromarray(photo)),
        ("progressive", dict(quality=85, progressive=True), Image.fromarray(photo)),
        ("gray_jpeg", dict(quality=90), Image.fromarray(photo[..., 1])),
    ):
        b = io.BytesIO()
        im.save(b, format="JPEG", **kw)
        data = b.getvalue()
        dec = pillow_samples(data)
        good[name] = (data, dec.reshape(dec.shape[0], dec.shape[1], -1), "jpg")

    for name, (data, exp, ext) in good.items():
        (out / f"{name}.{ext}").write_bytes(data)
        np.save(out / f"{name}.npy", np.ascontiguousarray(exp))

    rgb8 = good["rgb8"][0]
    idat_at = rgb8.index(b"IDAT")
    bad = {
        "truncated.png": rgb8[: idat_at + 20],
        "truncated_header.png": rgb8[:20],
        "truncated.jpg": good["photo420"][0][: len(good["photo420"][0]) * 2 // 3],
        "zero_width.png": header_only_png(0, 5),
        "huge.png": header_only_png(100000, 100000),
        "bomb.png": header_only_png(16000, 16000),  # 2.6e8 pixels claimed by a tiny file
        "not_an_image.gif": b"GIF89a\x01\x00\x01\x00\x00\x00\x00;",
        "random.bin": bytes(rng.integers(0, 256, size=64, dtype=np.uint8)),
    }
    crc = bytearray(rgb8)
    idat_len = struct.unpack(">I", rgb8[idat_at - 4: idat_at])[0]
    crc[idat_at + 4 + idat_len] ^= 0xFF  # the first IDAT's stored CRC: its data no longer matches
    bad["corrupt_crc.png"] = bytes(crc)
    # IDAT whose zlib stream is broken but whose CRC is right: libpng reports the inflate error.
    bad["corrupt_zlib.png"] = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", W, H, 8, 2, 0, 0, 0)) +
                               chunk(b"IDAT", b"\x78\x9c" + bytes(range(200, 240))) + chunk(b"IEND", b""))
    jpg = bytearray(good["photo420"][0])
    sof = jpg.index(b"\xff\xc0")
    huge_jpg = bytearray(jpg)
    huge_jpg[sof + 5: sof + 9] = struct.pack(">HH", 60000, 60000)
    bad["huge.jpg"] = bytes(huge_jpg)
    b = io.BytesIO()
    Image.fromarray(photo).save(b, format="JPEG", quality=85, progressive=True, subsampling=0)
    prog = bytearray(b.getvalue())
    sof2 = prog.index(b"\xff\xc2")
    prog[sof2 + 5: sof2 + 9] = struct.pack(">HH", 16000, 16000)  # 4:4:4 coefficients would need 1.5 GB
    bad["memory_hog.jpg"] = bytes(prog)
    jpg[sof + 4] = 7  # sample precision 7: libjpeg's error_exit
    bad["corrupt_sof.jpg"] = bytes(jpg)
    scan = bytearray(good["photo420"][0])
    sos = scan.index(b"\xff\xda")
    scan[sos + 40: sos + 42] = b"\xff\xd0"  # a restart marker where none is expected: the data segment ends early
    bad["corrupt_scan.jpg"] = bytes(scan)
    for name, data in bad.items():
        (out / name).write_bytes(data)

    corpus = args.corpus
    if corpus.exists():
        shutil.rmtree(corpus)
    corpus.mkdir(parents=True)
    for name in ("rgb8.png", "gray1.png", "palette4_trns.png", "interlaced_gray16.png", "gama.png",
                 "photo420.jpg", "progressive.jpg", "gray_jpeg.jpg", "truncated.png", "corrupt_scan.jpg"):
        shutil.copy(out / name, corpus / name)
    print(f"wrote {len(good)} images, {len(bad)} broken files to {out}; seeded {corpus}")


if __name__ == "__main__":
    main()
