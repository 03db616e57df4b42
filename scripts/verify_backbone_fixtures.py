#!/usr/bin/env python3
"""Independent check of tests/fixtures/backbones: reads only the files (cases.json, weights,
inputs, features) and recomputes every case with a from-the-spec forward pass written with plain
tensor ops (docs/vit.md; no transformers / dinov2 / dinov3 model code), then compares.

    python scripts/verify_backbone_fixtures.py [tests/fixtures/backbones]

Needs torch (for matmuls, F.interpolate bicubic on the DINOv2 position grid, and reading .pth),
numpy and safetensors. Exits non-zero if any case differs by more than --tol (default 1e-4).
"""

import argparse
import json
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from script_deps import require  # noqa: E402
require(os.path.basename(__file__), "numpy>=1.22", "torch>=2.0", "safetensors>=0.3")

import numpy as np
import torch
import torch.nn.functional as F
from safetensors.torch import load_file

torch.set_num_threads(1)


def ln(x, w, b, eps):
    mu = x.mean(-1, keepdim=True)
    var = ((x - mu) ** 2).mean(-1, keepdim=True)
    return (x - mu) / torch.sqrt(var + eps) * w + b


def gelu(x):
    return 0.5 * x * (1.0 + torch.erf(x / math.sqrt(2.0)))


def to_common(sd, layout, family, depth, D):
    """Both file layouts -> one dict: cls, reg, pos, patch_w, patch_b, blocks[...], norm."""
    c = {"blocks": []}
    if layout == "original":
        c["cls"] = sd["cls_token"].reshape(1, D)
        c["reg"] = (sd.get("register_tokens", sd.get("storage_tokens"))
                    if family != "dinov2" else None)
        c["pos"] = sd.get("pos_embed")
        c["patch_w"], c["patch_b"] = sd["patch_embed.proj.weight"], sd["patch_embed.proj.bias"]
        c["periods"] = sd.get("rope_embed.periods")
        for i in range(depth):
            p = f"blocks.{i}."
            bias = sd[p + "attn.qkv.bias"]
            if p + "attn.qkv.bias_mask" in sd:
                bias = bias * sd[p + "attn.qkv.bias_mask"]
            c["blocks"].append(dict(
                n1=(sd[p + "norm1.weight"], sd[p + "norm1.bias"]),
                qkv=(sd[p + "attn.qkv.weight"], bias),
                proj=(sd[p + "attn.proj.weight"], sd[p + "attn.proj.bias"]),
                g1=sd[p + "ls1.gamma"], g2=sd[p + "ls2.gamma"],
                n2=(sd[p + "norm2.weight"], sd[p + "norm2.bias"]),
                fc1=(sd[p + "mlp.fc1.weight"], sd[p + "mlp.fc1.bias"]),
                fc2=(sd[p + "mlp.fc2.weight"], sd[p + "mlp.fc2.bias"])))
        c["norm"] = (sd["norm.weight"], sd["norm.bias"])
        return c
    if family.startswith("dinov2"):
        c["cls"] = sd["embeddings.cls_token"].reshape(1, D)
        c["reg"] = sd.get("embeddings.register_tokens")
        c["pos"] = sd["embeddings.position_embeddings"]
        c["patch_w"] = sd["embeddings.patch_embeddings.projection.weight"]
        c["patch_b"] = sd["embeddings.patch_embeddings.projection.bias"]
        for i in range(depth):
            p = f"encoder.layer.{i}."
            a = p + "attention.attention."
            c["blocks"].append(dict(
                n1=(sd[p + "norm1.weight"], sd[p + "norm1.bias"]),
                qkv=(torch.cat([sd[a + s + ".weight"] for s in ("query", "key", "value")]),
                     torch.cat([sd[a + s + ".bias"] for s in ("query", "key", "value")])),
                proj=(sd[p + "attention.output.dense.weight"], sd[p + "attention.output.dense.bias"]),
                g1=sd[p + "layer_scale1.lambda1"], g2=sd[p + "layer_scale2.lambda1"],
                n2=(sd[p + "norm2.weight"], sd[p + "norm2.bias"]),
                fc1=(sd[p + "mlp.fc1.weight"], sd[p + "mlp.fc1.bias"]),
                fc2=(sd[p + "mlp.fc2.weight"], sd[p + "mlp.fc2.bias"])))
        c["norm"] = (sd["layernorm.weight"], sd["layernorm.bias"])
        return c
    c["cls"] = sd["embeddings.cls_token"].reshape(1, D)
    c["reg"] = sd["embeddings.register_tokens"]
    c["pos"] = None
    c["patch_w"], c["patch_b"] = sd["embeddings.patch_embeddings.weight"], sd["embeddings.patch_embeddings.bias"]
    c["periods"] = None
    for i in range(depth):
        p = f"layer.{i}.attention."
        q = f"layer.{i}."
        c["blocks"].append(dict(
            n1=(sd[q + "norm1.weight"], sd[q + "norm1.bias"]),
            qkv=(torch.cat([sd[p + s + "_proj.weight"] for s in ("q", "k", "v")]),
                 torch.cat([sd[p + "q_proj.bias"], torch.zeros(D), sd[p + "v_proj.bias"]])),
            proj=(sd[p + "o_proj.weight"], sd[p + "o_proj.bias"]),
            g1=sd[q + "layer_scale1.lambda1"], g2=sd[q + "layer_scale2.lambda1"],
            n2=(sd[q + "norm2.weight"], sd[q + "norm2.bias"]),
            fc1=(sd[q + "mlp.up_proj.weight"], sd[q + "mlp.up_proj.bias"]),
            fc2=(sd[q + "mlp.down_proj.weight"], sd[q + "mlp.down_proj.bias"])))
    c["norm"] = (sd["norm.weight"], sd["norm.bias"])
    return c


def pos_embed(pos, h, w, mode, H, W):
    N = pos.shape[1] - 1
    M = int(round(math.sqrt(N)))
    if h * w == N and H == W:
        return pos[0]
    grid = pos[0, 1:].reshape(M, M, -1).permute(2, 0, 1)[None]
    if mode == "scale_offset_0.1":
        kw = dict(scale_factor=((h + 0.1) / M, (w + 0.1) / M), antialias=False)
    elif mode == "size":
        kw = dict(size=(h, w), antialias=False)
    else:
        kw = dict(size=(h, w), antialias=True)
    g = F.interpolate(grid, mode="bicubic", align_corners=False, **kw)[0]
    return torch.cat([pos[0, :1], g.permute(1, 2, 0).reshape(h * w, -1)])


def rope_tables(h, w, periods, inv_freq):
    cy = 2 * (torch.arange(h, dtype=torch.float32) + 0.5) / h - 1
    cx = 2 * (torch.arange(w, dtype=torch.float32) + 0.5) / w - 1
    yy, xx = torch.meshgrid(cy, cx, indexing="ij")
    coords = torch.stack([yy.flatten(), xx.flatten()], -1)  # [hw, 2]
    if periods is not None:
        ang = 2 * math.pi * coords[:, :, None] / periods[None, None, :]
    else:
        ang = 2 * math.pi * coords[:, :, None] * inv_freq[None, None, :]
    ang = ang.reshape(h * w, -1)
    ang = torch.cat([ang, ang], -1)
    return torch.cos(ang), torch.sin(ang)


def forward(c, x, arch, layout, taps):
    D, heads, p, eps = arch["embed_dim"], arch["heads"], arch["patch"], arch["ln_eps"]
    d = D // heads
    H, W = x.shape[-2:]
    h, w = H // p, W // p
    # patch embedding as a GEMM over (c, ky, kx)-flattened patches; remainder floored away
    xp = x[:, : h * p, : w * p].reshape(3, h, p, w, p).permute(1, 3, 0, 2, 4).reshape(h * w, -1)
    t = xp @ c["patch_w"].reshape(D, -1).T + c["patch_b"]
    rope = None
    if arch["pos_interp"][layout] == "rope":
        inv = torch.tensor(arch["rope"]["inv_freq_hf"], dtype=torch.float32)
        rope = rope_tables(h, w, c["periods"], inv)
        tok = torch.cat([c["cls"], c["reg"].reshape(-1, D), t])
    else:
        pe = pos_embed(c["pos"], h, w, arch["pos_interp"][layout], H, W)
        tok = torch.cat([c["cls"], t]) + pe
        if c["reg"] is not None:
            tok = torch.cat([tok[:1], c["reg"].reshape(-1, D), tok[1:]])
    pre = 1 + arch["registers"]
    outs = []
    for i, b in enumerate(c["blocks"]):
        y = ln(tok, *b["n1"], eps)
        qkv = y @ b["qkv"][0].T + b["qkv"][1]
        q, k, v = [qkv[:, s * D:(s + 1) * D].reshape(-1, heads, d).transpose(0, 1) for s in range(3)]
        if rope is not None:
            cos, sin = rope

            def rot(z):
                zp = z[:, pre:]
                half = torch.cat([-zp[..., d // 2:], zp[..., : d // 2]], -1)
                return torch.cat([z[:, :pre], zp * cos + half * sin], 1)
            q, k = rot(q), rot(k)
        att = torch.softmax(q @ k.transpose(1, 2) / math.sqrt(d), -1)
        o = (att @ v).transpose(0, 1).reshape(-1, D)
        tok = tok + b["g1"] * (o @ b["proj"][0].T + b["proj"][1])
        y = ln(tok, *b["n2"], eps)
        y = gelu(y @ b["fc1"][0].T + b["fc1"][1]) @ b["fc2"][0].T + b["fc2"][1]
        tok = tok + b["g2"] * y
        if i in taps:
            outs.append(ln(tok, *c["norm"], eps)[pre:].reshape(h, w, D))
    return torch.stack(outs)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("root", nargs="?", default="tests/fixtures/backbones")
    ap.add_argument("--tol", type=float, default=1e-4)
    a = ap.parse_args()
    worst, n, bad = 0.0, 0, 0
    for fam in sorted(os.listdir(a.root)):
        cj = os.path.join(a.root, fam, "cases.json")
        if not os.path.isfile(cj):
            continue
        arch = json.load(open(cj))
        base = os.path.dirname(cj)
        sds = {"hf": load_file(os.path.join(base, arch["weights"]["hf"])),
               "original": torch.load(os.path.join(base, arch["weights"]["original"]),
                                      weights_only=True)}
        commons = {k: to_common(v, k, fam, arch["depth"], arch["embed_dim"]) for k, v in sds.items()}
        for case in arch["cases"]:
            x = torch.from_numpy(np.load(os.path.join(base, case["input"])))
            ref = np.load(os.path.join(base, case["features"]))
            assert list(x.shape) == [3] + case["input_size"], case["name"]
            assert list(ref.shape) == [len(case["taps"])] + case["grid"] + [arch["embed_dim"]]
            with torch.no_grad():
                got = forward(commons[case["layout"]], x.double().float(), arch, case["layout"],
                              case["taps"]).numpy()
            err = float(np.abs(got.astype(np.float64) - ref).max())
            worst, n = max(worst, err), n + 1
            bad += err > a.tol
            print(f"{'ok  ' if err <= a.tol else 'FAIL'} {fam}/{case['name']}: "
                  f"{case['input_size']} taps {case['taps']} max abs diff {err:.2e}")
    print(f"{n - bad} passed, {bad} failed (worst {worst:.2e}, tol {a.tol:g})")
    return 1 if bad or n == 0 else 0


if __name__ == "__main__":
    sys.exit(main())
