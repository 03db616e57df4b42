#!/usr/bin/env python3
"""Writes the torch.nn.functional.interpolate reference fixtures under tests/fixtures/resample/.

PyPI packages: torch, numpy.

Each small case is one line of cases.txt: `name mode input out_h out_w scale_h scale_w` (scale "-" = by size),
with the input in <input>.npy and torch's output in <name>.npy (float32, [C, H, W]). The full-size frame case
(bilinear antialiased 2048x1024 -> 630x308, 3 channels) uses a procedural 8-bit input that the C++ test rebuilds
with the same integer formula (synthetic_frame below), so no input file is stored; its output is stored as every
4th row plus the last (frame_rows.npy) and the float64 row and column sums of the whole output.
"""
import argparse
import pathlib

import os
import sys
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from script_deps import require  # noqa: E402
require(os.path.basename(__file__), "numpy>=1.22", "torch>=1.13")

import numpy as np
import torch
import torch.nn.functional as F

MODES = {
    "bilinear": ("bilinear", False),
    "bilinear_aa": ("bilinear", True),
    "bicubic": ("bicubic", False),
    "bicubic_aa": ("bicubic", True),
}


def synthetic_frame(height, width):
    """uint8 [height, width, 3]: triangle waves + hard-edged checks + hashed noise, integer arithmetic only."""
    y, x = np.mgrid[0:height, 0:width].astype(np.uint32)
    planes = []
    for c in range(3):
        cu = np.uint32(c)
        t = (x * (cu + 2) + y * (3 - cu)) % 512
        tri = np.where(t < 256, t, 511 - t)
        edge = ((x // 37 + y // 23) % 2) * 60
        h = (x * np.uint32(73856093)) ^ (y * np.uint32(19349663)) ^ (cu * np.uint32(83492791) + np.uint32(1))
        h = (h * np.uint32(0x9E3779B1)) >> np.uint32(26)
        planes.append((tri * 6 + edge * 4 + h * 4) // 8)
    return np.stack(planes, axis=-1).astype(np.uint8)


def run(x, mode, size=None, scale=None):
    m, aa = MODES[mode]
    t = torch.from_numpy(x)[None]
    if scale is not None:
        y = F.interpolate(t, scale_factor=scale, mode=m, align_corners=False, antialias=aa)
    else:
        y = F.interpolate(t, size=size, mode=m, align_corners=False, antialias=aa)
    return y[0].numpy()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    root = pathlib.Path(__file__).resolve().parent.parent
    ap.add_argument("--out", type=pathlib.Path, default=root / "tests/fixtures/resample")
    args = ap.parse_args()
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    # Two threads: with one, torch sends 3-channel bilinear (no antialias) to its channels-last kernel.
    torch.set_num_threads(2)
    rng = np.random.default_rng(20240611)

    inputs = {
        # image-like values in [0, 1]
        "img_small": (rng.integers(0, 256, size=(3, 61, 83)).astype(np.float32) / np.float32(255)),
        # position-embedding-like: DINOv2's 37x37 grid, unbounded values
        "pos37": rng.standard_normal((8, 37, 37)).astype(np.float32),
        # logit-like grids for the upsampling of scores
        "grid_11x9": rng.standard_normal((2, 11, 9)).astype(np.float32) * 4,
        "grid_13x17": rng.standard_normal((3, 13, 17)).astype(np.float32) * 4,
    }
    for name, x in inputs.items():
        np.save(out / f"{name}.npy", x)

    def dino(g):  # DINOv2 interpolate_pos_encoding offset: (g + 0.1) / 37
        return (g + 0.1) / 37.0

    cases = [
        ("aa_down", "bilinear_aa", "img_small", (17, 29), None),
        ("aa_up", "bilinear_aa", "img_small", (100, 128), None),
        ("aa_mixed", "bilinear_aa", "img_small", (30, 150), None),
        ("aa_one", "bilinear_aa", "img_small", (1, 1), None),
        ("aa_same", "bilinear_aa", "img_small", (61, 83), None),
        ("aa_cols_only", "bilinear_aa", "img_small", (61, 20), None),
        ("aa_scale", "bilinear_aa", "img_small", None, (0.37, 0.61)),
        ("bl_up", "bilinear", "img_small", (122, 200), None),
        ("bl_down", "bilinear", "img_small", (20, 31), None),
        ("bl_one", "bilinear", "img_small", (1, 1), None),
        ("bl_scale14", "bilinear", "grid_11x9", None, (14.0, 14.0)),
        ("bl_scale_frac", "bilinear", "grid_13x17", None, (2.3, 1.7)),
        ("bl_size_frac", "bilinear", "grid_13x17", (29, 28), None),
        ("bc_scale_22x45", "bicubic", "pos37", None, (dino(22), dino(45))),
        ("bc_scale_45x22", "bicubic", "pos37", None, (dino(45), dino(22))),
        ("bc_scale_3x7", "bicubic", "pos37", None, (dino(3), dino(7))),
        ("bc_size_22x45", "bicubic", "pos37", (22, 45), None),
        ("bc_size_45x22", "bicubic", "pos37", (45, 22), None),
        ("bc_size_3x7", "bicubic", "pos37", (3, 7), None),
        ("bc_size_up", "bicubic", "pos37", (64, 50), None),
        ("bc_same", "bicubic", "pos37", (37, 37), None),
        ("bcaa_22x45", "bicubic_aa", "pos37", (22, 45), None),
        ("bcaa_45x22", "bicubic_aa", "pos37", (45, 22), None),
        ("bcaa_3x7", "bicubic_aa", "pos37", (3, 7), None),
        ("bcaa_up", "bicubic_aa", "pos37", (64, 50), None),
        ("bcaa_scale", "bicubic_aa", "pos37", None, (dino(22), dino(45))),
    ]
    lines = ["# name mode input out_h out_w scale_h scale_w  (scale '-' = by size); written by "
             "scripts/make_resample_fixtures.py"]
    for name, mode, inp, size, scale in cases:
        y = run(inputs[inp], mode, size=size, scale=scale)
        np.save(out / f"{name}.npy", np.ascontiguousarray(y, dtype=np.float32))
        sh, sw = (repr(float(s)) for s in scale) if scale else ("-", "-")
        lines.append(f"{name} {mode} {inp} {y.shape[1]} {y.shape[2]} {sh} {sw}")
    (out / "cases.txt").write_text("\n".join(lines) + "\n")

    # preprocess: torchvision-style resize (interpolate, antialias) then Normalize (sub mean, div std, float32).
    mean = torch.tensor([0.485, 0.456, 0.406], dtype=torch.float32)[:, None, None]
    std = torch.tensor([0.229, 0.224, 0.225], dtype=torch.float32)[:, None, None]
    y = torch.from_numpy(run(inputs["img_small"], "bilinear_aa", size=(28, 42)))
    np.save(out / "preprocess_img_small_28x42.npy", ((y - mean) / std).numpy())

    frame = torch.from_numpy(synthetic_frame(1024, 2048)).permute(2, 0, 1).float() / 255  # [3, 1024, 2048]
    y = F.interpolate(frame[None], size=(308, 630), mode="bilinear", align_corners=False, antialias=True)[0]
    y = y.numpy()
    rows = list(range(0, 308, 4)) + [307]
    np.save(out / "frame_rows.npy", np.ascontiguousarray(y[:, rows, :], dtype=np.float32))
    np.save(out / "frame_row_sums.npy", y.astype(np.float64).sum(axis=2))
    np.save(out / "frame_col_sums.npy", y.astype(np.float64).sum(axis=1))
    print(f"wrote {len(cases)} cases and the frame case to {out}")


if __name__ == "__main__":
    main()
