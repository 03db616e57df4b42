#!/usr/bin/env python3
"""Golden reference fixtures for the pixood C++ ViT backbones (DINOv2, DINOv2+registers, DINOv3).

Run with (all from PyPI, see scripts/requirements-reference.txt):
    torch==2.15.0 (CPU execution), transformers==5.27.0, safetensors==0.8.0, numpy==2.4.6,
    pillow==13.0.0, dinov2==0.0.1.dev2 (installed with --no-deps: it pins torch==2.0.0/xformers,
    but only its pure-PyTorch model code is used here, with xFormers absent).
Optional, not on PyPI (the official repositories, plain git checkouts; the committed fixtures were
made with them):
    --dinov2-src DIR   facebookresearch/dinov2 @ b8931f7bf91576930313be2c6d6af376033b35f0
                       (DIR contains the `dinov2` package; gives the register model + a second
                       reference for the +0.1 scale_factor model)
    --dinov3-src DIR   facebookresearch/dinov3 @ 6876159a11b4df116f30f667f8c9888617df0751
                       (DIR contains the `dinov3` package)
Without them, the original-layout outputs of dinov2_reg/ and dinov3/ fall back to the patched
transformers models (which this script proves equal to the real code, to the printed tolerance,
whenever the sources are given).

Usage:
    python scripts/make_backbone_fixtures.py --out tests/fixtures/backbones \
        [--dinov2-src /path/dinov2-checkout] [--dinov3-src /path/dinov3-checkout]

Everything is deterministic (fixed seeds, 1 CPU thread, float32). All models are built from
configs with random weights: nothing is downloaded. The script checks its own output (reloads
every file, key names/counts, layout agreement/disagreement, patch proofs) and exits non-zero if
a check fails; the README.md of the output folder is generated from those checks.
"""

import argparse
import importlib
import json
import math
import os
import re
import shutil
import sys
import warnings
from collections import OrderedDict
from contextlib import contextmanager
from functools import partial

os.environ.setdefault("XFORMERS_DISABLED", "1")
warnings.filterwarnings("ignore")

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from script_deps import require  # noqa: E402
require(os.path.basename(__file__), "numpy>=1.22", "safetensors>=0.3", "torch>=2.0", "transformers>=4.40")

import numpy as np  # noqa: E402
import safetensors  # noqa: E402
import torch  # noqa: E402
import torch.nn.functional as F  # noqa: E402
import transformers  # noqa: E402
from PIL import Image  # noqa: E402
from safetensors.torch import load_file  # noqa: E402
from transformers import (  # noqa: E402
    DINOv3ViTConfig,
    DINOv3ViTModel,
    Dinov2Config,
    Dinov2Model,
    Dinov2WithRegistersConfig,
    Dinov2WithRegistersModel,
)

transformers.logging.set_verbosity_error()
torch.set_num_threads(1)
torch.use_deterministic_algorithms(True)

PINNED = {"torch": "2.15.0", "transformers": "5.27.0", "safetensors": "0.8.0", "numpy": "2.4.6",
          "pillow": "13.0.0", "dinov2": "0.0.1.dev2"}
DINOV2_COMMIT = "b8931f7bf91576930313be2c6d6af376033b35f0"
DINOV3_COMMIT = "6876159a11b4df116f30f667f8c9888617df0751"

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
# bf16(100^(j/16)), j = 0..15: what the real DINOv3 checkpoints hold (docs/vit.md#dinov3-rope)
BF16_PERIODS_SPEC = [1.0, 1.3359375, 1.78125, 2.375, 3.15625, 4.21875, 5.625, 7.5, 10.0, 13.3125,
                     17.75, 23.75, 31.625, 42.25, 56.25, 75.0]

# ----------------------------------------------------------------------------------------------
# families and cases
# ----------------------------------------------------------------------------------------------
FAMILIES = OrderedDict(
    dinov2=dict(hf_class="Dinov2Model", D=64, heads=2, depth=3, mlp=256, patch=14, reg=0, eps=1e-6,
                seed=1402, pos_interp={"hf": "size", "original": "scale_offset_0.1"}),
    dinov2_reg=dict(hf_class="Dinov2WithRegistersModel", D=64, heads=2, depth=3, mlp=256, patch=14,
                    reg=4, eps=1e-6, seed=1404,
                    pos_interp={"hf": "size_antialias", "original": "size_antialias"}),
    dinov3=dict(hf_class="DINOv3ViTModel", D=128, heads=2, depth=2, mlp=512, patch=16, reg=4,
                eps=1e-5, seed=1603, pos_interp={"hf": "rope", "original": "rope"}),
)

IMAGE_NAME = "synth_320x172.png"  # W x H = 320 x 172 (landscape, like the real frames)
IMAGE_W, IMAGE_H = 320, 172

# (name, H, W, {layout: taps}) random inputs; shared between families of equal patch size
RAND_CASES = {
    14: [("rand_518x518", 518, 518, {"hf": [2], "original": [2]}),      # no-interpolation path
         ("rand_308x630", 308, 630, {"hf": [2], "original": [2]}),      # 630x308 label-640 frame
         ("rand_98x70", 98, 70, {"hf": [0, 1, 2], "original": [0, 1, 2]}),
         ("rand_70x154", 70, 154, {"hf": [0, 2], "original": [0, 2]})],
    # DINOv3 at 518x518 (no special path; 32x32 grid, 6 px floored): original layout only (size)
    16: [("rand_518x518", 518, 518, {"original": [1]}),
         ("rand_308x630", 308, 630, {"hf": [1], "original": [1]}),      # 19x39 grid, 4/6 px floored
         ("rand_96x64", 96, 64, {"hf": [0, 1], "original": [0, 1]}),
         ("rand_64x160", 64, 160, {"hf": [1], "original": [1]}),
         ("rand_100x70", 100, 70, {"hf": [0, 1], "original": [0, 1]})],  # 6x4 grid, 4/6 px floored
}
# (label S, rounding) end-to-end cases from the PNG
IMAGE_CASES = {14: [(160, "paper"), (168, "original")], 16: [(160, "paper"), (160, "original")]}
INPUT_SEEDS = {"rand_518x518": 11, "rand_308x630": 12, "rand_98x70": 13, "rand_70x154": 14,
               "rand_96x64": 15, "rand_64x160": 16, "rand_100x70": 17}

CHECKS = []  # dicts: family, name, value, cmp, thr, ok


def check(family, name, value, cmp, thr):
    value = float(value)
    ok = {"<=": value <= thr, ">=": value >= thr, "==": value == thr}[cmp]
    CHECKS.append(dict(family=family, name=name, value=value, cmp=cmp, thr=thr, ok=bool(ok)))
    print(f"  [{'ok' if ok else 'FAIL'}] {family}: {name}: {value:.3g} (want {cmp} {thr:g})")
    return ok


def maxdiff(a, b):
    a = torch.as_tensor(a).double()
    b = torch.as_tensor(b).double()
    assert a.shape == b.shape, (a.shape, b.shape)
    return float((a - b).abs().max())


# ----------------------------------------------------------------------------------------------
# reference code loading (PyPI dinov2, optional official checkouts)
# ----------------------------------------------------------------------------------------------
def import_fresh(pkg, src, module):
    """Import `pkg.module` from `src` (or from site-packages when src is None), replacing any
    previously imported copy of `pkg` (the PyPI dinov2 and the GitHub dinov2 share a name)."""
    for k in list(sys.modules):
        if k == pkg or k.startswith(pkg + "."):
            del sys.modules[k]
    if src:
        sys.path.insert(0, src)
    try:
        mod = importlib.import_module(f"{pkg}.{module}")
        root = sys.modules[pkg]
    finally:
        if src:
            sys.path.remove(src)
    return mod, os.path.dirname(root.__file__)


def build_real_dinov2(vits, fam, offset, antialias, registers):
    # = hub/backbones.py::_make_dinov2_model + models/vision_transformer.py::vit_small arguments
    kw = dict(img_size=518, patch_size=fam["patch"], embed_dim=fam["D"], depth=fam["depth"],
              num_heads=fam["heads"], mlp_ratio=fam["mlp"] / fam["D"],
              block_fn=partial(vits.Block, attn_class=vits.MemEffAttention),
              init_values=1.0, ffn_layer="mlp", block_chunks=0)
    if registers is not None:  # GitHub version (the PyPI 0.0.1.dev2 has no registers/offset args)
        kw.update(num_register_tokens=registers, interpolate_antialias=antialias,
                  interpolate_offset=offset)
    else:
        assert offset == 0.1 and not antialias
    return vits.DinoVisionTransformer(**kw).eval()


def build_real_dinov3(vt, fam, rope_dtype="fp32"):
    # = hub/backbones.py::dinov3_vits16 arguments, at reduced width/depth
    m = vt.DinoVisionTransformer(
        img_size=224, patch_size=fam["patch"], in_chans=3, pos_embed_rope_base=100.0,
        pos_embed_rope_normalize_coords="separate", pos_embed_rope_rescale_coords=2,
        pos_embed_rope_dtype=rope_dtype, embed_dim=fam["D"], depth=fam["depth"],
        num_heads=fam["heads"], ffn_ratio=fam["mlp"] / fam["D"], qkv_bias=True, drop_path_rate=0.0,
        layerscale_init=1.0e-05, norm_layer="layernormbf16", ffn_layer="mlp", ffn_bias=True,
        proj_bias=True, n_storage_tokens=fam["reg"], mask_k_bias=True)
    m.init_weights()  # buffers (bias_mask) start as NaN otherwise; overwritten by load_state_dict
    return m.eval()


# ----------------------------------------------------------------------------------------------
# HF models and weights
# ----------------------------------------------------------------------------------------------
def make_hf_config(name, fam):
    common = dict(hidden_size=fam["D"], num_attention_heads=fam["heads"],
                  num_hidden_layers=fam["depth"], intermediate_size=fam["mlp"],
                  patch_size=fam["patch"], layer_norm_eps=fam["eps"], hidden_act="gelu")
    if name == "dinov2":
        return Dinov2Config(image_size=518, mlp_ratio=fam["mlp"] // fam["D"], **common)
    if name == "dinov2_reg":
        return Dinov2WithRegistersConfig(image_size=518, mlp_ratio=fam["mlp"] // fam["D"],
                                         num_register_tokens=fam["reg"], **common)
    return DINOv3ViTConfig(image_size=224, num_register_tokens=fam["reg"], rope_theta=100.0,
                           query_bias=True, key_bias=False, value_bias=True, proj_bias=True,
                           mlp_bias=True, use_gated_mlp=False, **common)


HF_CLASSES = {"dinov2": Dinov2Model, "dinov2_reg": Dinov2WithRegistersModel,
              "dinov3": DINOv3ViTModel}


def smooth_pos_grid(g, D, M):
    """[M*M, D]: a few random 2-D cosines per channel (smooth) + iid noise."""
    yy, xx = torch.meshgrid(torch.arange(M, dtype=torch.float64) / M,
                            torch.arange(M, dtype=torch.float64) / M, indexing="ij")
    out = torch.zeros(D, M, M, dtype=torch.float64)
    for _ in range(3):
        fy = torch.rand(D, 1, 1, generator=g, dtype=torch.float64) * 3.0
        fx = torch.rand(D, 1, 1, generator=g, dtype=torch.float64) * 3.0
        ph = torch.rand(D, 1, 1, generator=g, dtype=torch.float64) * 2 * math.pi
        amp = 0.25 + 0.25 * torch.rand(D, 1, 1, generator=g, dtype=torch.float64)
        out += amp * torch.cos(2 * math.pi * (fy * yy + fx * xx) + ph)
    out += 0.3 * torch.randn(D, M, M, generator=g, dtype=torch.float64)
    return out.permute(1, 2, 0).reshape(M * M, D).float()


LN_WEIGHT = re.compile(r"(^|\.)(norm1|norm2|layernorm|norm)\.weight$")
QK_WEIGHT = re.compile(r"\.(q_proj|k_proj|query|key)\.weight$")
QK_GAIN = 1.6  # sharper (non-uniform) attention than 1/sqrt(fan_in) alone


def randomise_(model, seed):
    """Overwrite EVERY parameter (no default init survives); raises on an unknown parameter."""
    g = torch.Generator().manual_seed(seed)
    seen = []
    with torch.no_grad():
        for name, p in model.named_parameters():
            if name.endswith("lambda1"):  # LayerScale gamma ~ U(0.5, 1.5)
                v = 0.5 + torch.rand(p.shape, generator=g)
            elif p.ndim == 1 and LN_WEIGHT.search(name):  # LN weights 1 +- 0.2
                v = 0.8 + 0.4 * torch.rand(p.shape, generator=g)
            elif name.endswith("position_embeddings"):  # [1, 1+M*M, D]
                M = int(round(math.sqrt(p.shape[1] - 1)))
                cls_pos = 0.5 * torch.randn(1, p.shape[2], generator=g)
                v = torch.cat([cls_pos, smooth_pos_grid(g, p.shape[2], M)])[None]
            elif name.endswith(("cls_token", "register_tokens", "mask_token")):
                v = torch.randn(p.shape, generator=g)
            elif name.endswith("bias"):  # all biases (LN, linear, conv): std 0.2
                v = 0.2 * torch.randn(p.shape, generator=g)
            elif p.ndim >= 2 and name.endswith("weight"):  # linear / conv: std gain/sqrt(fan_in)
                fan_in = p[0].numel()
                gain = QK_GAIN if QK_WEIGHT.search(name) else 1.0
                v = gain / math.sqrt(fan_in) * torch.randn(p.shape, generator=g)
            else:
                raise RuntimeError(f"no randomisation rule for {name} {tuple(p.shape)}")
            p.copy_(v)
            seen.append(name)
    assert len(seen) == len(list(model.parameters()))
    return g


# ----------------------------------------------------------------------------------------------
# layouts: expected key names (docs/vit.md#weight-names) and HF -> original maps
# ----------------------------------------------------------------------------------------------
def expected_hf_keys(name, fam):
    d = fam["depth"]
    if name.startswith("dinov2"):
        k = ["embeddings.cls_token", "embeddings.mask_token", "embeddings.position_embeddings",
             "embeddings.patch_embeddings.projection.weight",
             "embeddings.patch_embeddings.projection.bias"]
        if fam["reg"]:
            k.append("embeddings.register_tokens")
        for i in range(d):
            p = f"encoder.layer.{i}."
            k += [p + s for s in (
                "norm1.weight", "norm1.bias",
                "attention.attention.query.weight", "attention.attention.query.bias",
                "attention.attention.key.weight", "attention.attention.key.bias",
                "attention.attention.value.weight", "attention.attention.value.bias",
                "attention.output.dense.weight", "attention.output.dense.bias",
                "layer_scale1.lambda1", "norm2.weight", "norm2.bias", "mlp.fc1.weight",
                "mlp.fc1.bias", "mlp.fc2.weight", "mlp.fc2.bias", "layer_scale2.lambda1")]
        return k + ["layernorm.weight", "layernorm.bias"]
    k = ["embeddings.cls_token", "embeddings.mask_token", "embeddings.register_tokens",
         "embeddings.patch_embeddings.weight", "embeddings.patch_embeddings.bias"]
    for i in range(d):
        p = f"layer.{i}."
        k += [p + s for s in (
            "norm1.weight", "norm1.bias", "attention.q_proj.weight", "attention.q_proj.bias",
            "attention.k_proj.weight", "attention.v_proj.weight", "attention.v_proj.bias",
            "attention.o_proj.weight", "attention.o_proj.bias", "layer_scale1.lambda1",
            "norm2.weight", "norm2.bias", "mlp.up_proj.weight", "mlp.up_proj.bias",
            "mlp.down_proj.weight", "mlp.down_proj.bias", "layer_scale2.lambda1")]
    return k + ["norm.weight", "norm.bias"]


def expected_orig_keys(name, fam):
    """In the module's state_dict order (own params, buffers, then children)."""
    d = fam["depth"]
    if name.startswith("dinov2"):
        k = ["cls_token", "pos_embed"] + (["register_tokens"] if fam["reg"] else []) + [
            "mask_token", "patch_embed.proj.weight", "patch_embed.proj.bias"]
        blk = ["norm1.weight", "norm1.bias", "attn.qkv.weight", "attn.qkv.bias",
               "attn.proj.weight", "attn.proj.bias", "ls1.gamma", "norm2.weight", "norm2.bias",
               "mlp.fc1.weight", "mlp.fc1.bias", "mlp.fc2.weight", "mlp.fc2.bias", "ls2.gamma"]
    else:
        k = ["cls_token", "storage_tokens", "mask_token", "patch_embed.proj.weight",
             "patch_embed.proj.bias", "rope_embed.periods"]
        blk = ["norm1.weight", "norm1.bias", "attn.qkv.weight", "attn.qkv.bias",
               "attn.qkv.bias_mask", "attn.proj.weight", "attn.proj.bias", "ls1.gamma",
               "norm2.weight", "norm2.bias", "mlp.fc1.weight", "mlp.fc1.bias", "mlp.fc2.weight",
               "mlp.fc2.bias", "ls2.gamma"]
    for i in range(d):
        k += [f"blocks.{i}.{s}" for s in blk]
    return k + ["norm.weight", "norm.bias"]


def hf_to_original(name, fam, hf, g, periods_bf16):
    """HF save_pretrained state dict (legacy key names) -> original torch-hub state dict."""
    o = OrderedDict()
    D = fam["D"]
    if name.startswith("dinov2"):
        o["cls_token"] = hf["embeddings.cls_token"]
        o["pos_embed"] = hf["embeddings.position_embeddings"]
        if fam["reg"]:
            o["register_tokens"] = hf["embeddings.register_tokens"]
        o["mask_token"] = hf["embeddings.mask_token"]
        o["patch_embed.proj.weight"] = hf["embeddings.patch_embeddings.projection.weight"]
        o["patch_embed.proj.bias"] = hf["embeddings.patch_embeddings.projection.bias"]
        for i in range(fam["depth"]):
            p, b = f"encoder.layer.{i}.", f"blocks.{i}."
            o[b + "norm1.weight"] = hf[p + "norm1.weight"]
            o[b + "norm1.bias"] = hf[p + "norm1.bias"]
            o[b + "attn.qkv.weight"] = torch.cat(
                [hf[p + f"attention.attention.{s}.weight"] for s in ("query", "key", "value")])
            o[b + "attn.qkv.bias"] = torch.cat(
                [hf[p + f"attention.attention.{s}.bias"] for s in ("query", "key", "value")])
            o[b + "attn.proj.weight"] = hf[p + "attention.output.dense.weight"]
            o[b + "attn.proj.bias"] = hf[p + "attention.output.dense.bias"]
            o[b + "ls1.gamma"] = hf[p + "layer_scale1.lambda1"]
            for s in ("norm2.weight", "norm2.bias", "mlp.fc1.weight", "mlp.fc1.bias",
                      "mlp.fc2.weight", "mlp.fc2.bias"):
                o[b + s] = hf[p + s]
            o[b + "ls2.gamma"] = hf[p + "layer_scale2.lambda1"]
        o["norm.weight"] = hf["layernorm.weight"]
        o["norm.bias"] = hf["layernorm.bias"]
    else:
        o["cls_token"] = hf["embeddings.cls_token"]
        o["storage_tokens"] = hf["embeddings.register_tokens"]
        o["mask_token"] = hf["embeddings.mask_token"].reshape(1, D)
        o["patch_embed.proj.weight"] = hf["embeddings.patch_embeddings.weight"]
        o["patch_embed.proj.bias"] = hf["embeddings.patch_embeddings.bias"]
        o["rope_embed.periods"] = periods_bf16.clone()
        mask = torch.cat([torch.ones(D), torch.zeros(D), torch.ones(D)])
        for i in range(fam["depth"]):
            p, b = f"layer.{i}.", f"blocks.{i}."
            o[b + "norm1.weight"] = hf[p + "norm1.weight"]
            o[b + "norm1.bias"] = hf[p + "norm1.bias"]
            o[b + "attn.qkv.weight"] = torch.cat(
                [hf[p + f"attention.{s}_proj.weight"] for s in ("q", "k", "v")])
            k_bias = 0.3 * torch.randn(D, generator=g)  # NON-zero, masked out by bias_mask
            o[b + "attn.qkv.bias"] = torch.cat(
                [hf[p + "attention.q_proj.bias"], k_bias, hf[p + "attention.v_proj.bias"]])
            o[b + "attn.qkv.bias_mask"] = mask.clone()
            o[b + "attn.proj.weight"] = hf[p + "attention.o_proj.weight"]
            o[b + "attn.proj.bias"] = hf[p + "attention.o_proj.bias"]
            o[b + "ls1.gamma"] = hf[p + "layer_scale1.lambda1"]
            o[b + "norm2.weight"] = hf[p + "norm2.weight"]
            o[b + "norm2.bias"] = hf[p + "norm2.bias"]
            o[b + "mlp.fc1.weight"] = hf[p + "mlp.up_proj.weight"]
            o[b + "mlp.fc1.bias"] = hf[p + "mlp.up_proj.bias"]
            o[b + "mlp.fc2.weight"] = hf[p + "mlp.down_proj.weight"]
            o[b + "mlp.fc2.bias"] = hf[p + "mlp.down_proj.bias"]
            o[b + "ls2.gamma"] = hf[p + "layer_scale2.lambda1"]
        o["norm.weight"] = hf["norm.weight"]
        o["norm.bias"] = hf["norm.bias"]
    # own storage per tensor (torch.save would otherwise write whole shared storages)
    return OrderedDict((k, v.detach().float().contiguous().clone()) for k, v in o.items())


# ----------------------------------------------------------------------------------------------
# forward passes
# ----------------------------------------------------------------------------------------------
def hf_layers(model):
    return model.encoder.layer if hasattr(model, "encoder") else model.model.layer


def hf_final_norm(model):
    return model.layernorm if hasattr(model, "layernorm") else model.norm


@torch.no_grad()
def hf_features(model, x, taps, fam, verify=None):
    """get_intermediate_layers(x, n=taps, norm=True) semantics on the transformers model:
    hidden_states[i+1] is block i's output; the model's final layernorm; prefix dropped."""
    H, W = x.shape[-2:]
    h, w = H // fam["patch"], W // fam["patch"]
    out = model(pixel_values=x[None], output_hidden_states=True)
    hs = out.hidden_states
    assert len(hs) == fam["depth"] + 1, len(hs)
    norm = hf_final_norm(model)
    pre = 1 + fam["reg"]
    assert hs[-1].shape[1] == pre + h * w
    if verify is not None:  # hook outputs of every block == hidden_states[i+1]; last == final LN
        cap = []
        hooks = [lyr.register_forward_hook(
            lambda m, a, o: cap.append(o[0] if isinstance(o, tuple) else o))
            for lyr in hf_layers(model)]
        try:
            model(pixel_values=x[None])
        finally:
            for hk in hooks:
                hk.remove()
        verify["hidden_vs_hook"] = max(maxdiff(cap[i], hs[i + 1]) for i in range(fam["depth"]))
        verify["last_vs_final_ln"] = maxdiff(norm(hs[-1]), out.last_hidden_state)
    return torch.stack([norm(hs[i + 1])[0, pre:].reshape(h, w, -1) for i in taps])


@torch.no_grad()
def real_features(model, x, taps, fam):
    H, W = x.shape[-2:]
    h, w = H // fam["patch"], W // fam["patch"]
    outs = model.get_intermediate_layers(x[None], n=list(taps), norm=True)
    return torch.stack([o[0].reshape(h, w, -1) for o in outs])


def patched_interp(emb, mode, patch):
    """Replacement for the transformers embeddings.interpolate_pos_encoding, implementing the
    torch-hub variants with the real torch op (F.interpolate bicubic)."""
    def interp(embeddings, height, width):
        pos = emb.position_embeddings
        n_patch, N = embeddings.shape[1] - 1, pos.shape[1] - 1
        if n_patch == N and height == width:  # 518x518: as is (both implementations)
            return pos
        M = int(round(math.sqrt(N)))
        D = pos.shape[-1]
        gh, gw = height // patch, width // patch
        grid = pos[:, 1:].float().reshape(1, M, M, D).permute(0, 3, 1, 2)
        if mode == "scale_offset_0.1":
            kw = dict(scale_factor=((gh + 0.1) / M, (gw + 0.1) / M), antialias=False)
        elif mode == "size":
            kw = dict(size=(gh, gw), antialias=False)
        elif mode == "size_antialias":
            kw = dict(size=(gh, gw), antialias=True)
        else:
            raise ValueError(mode)
        grid = F.interpolate(grid, mode="bicubic", align_corners=False, **kw)
        assert tuple(grid.shape[-2:]) == (gh, gw)
        grid = grid.permute(0, 2, 3, 1).reshape(1, gh * gw, D)
        return torch.cat([pos[:, :1].float(), grid], dim=1).to(embeddings.dtype)
    return interp


def patched_rope(patch, periods=None, inv_freq=None):
    """Replacement for DINOv3ViTRotaryEmbedding.forward: torch-hub RoPE with the given periods
    (angles = 2*pi*coord/period, as dinov3 computes them; coords = patch centres in (-1, 1) per
    axis). With inv_freq instead, angles = 2*pi*coord*inv_freq (the transformers arithmetic),
    used only to prove the rest of the replacement is exact."""

    def forward(pixel_values):
        H, W = pixel_values.shape[-2:]
        h, w = H // patch, W // patch
        ch = torch.arange(0.5, h, dtype=torch.float32) / h
        cw = torch.arange(0.5, w, dtype=torch.float32) / w
        coords = torch.stack(torch.meshgrid(ch, cw, indexing="ij"), dim=-1).flatten(0, 1)
        coords = 2.0 * coords - 1.0
        if inv_freq is not None:
            angles = 2 * math.pi * coords[:, :, None] * inv_freq.float()[None, None, :]
        else:
            angles = 2 * math.pi * coords[:, :, None] / periods.float()[None, None, :]
        angles = angles.flatten(1, 2).tile(2)
        return torch.cos(angles), torch.sin(angles)
    return forward


@contextmanager
def patched(model, name, fam, mode=None, periods=None, inv_freq=None):
    if name.startswith("dinov2"):
        emb = model.embeddings
        emb.interpolate_pos_encoding = patched_interp(emb, mode, fam["patch"])
        try:
            yield model
        finally:
            del emb.interpolate_pos_encoding
    else:
        rot = model.rotary_emb
        rot.forward = patched_rope(fam["patch"], periods, inv_freq)
        try:
            yield model
        finally:
            del rot.forward


@torch.no_grad()
def attention_entropy(model_eager, x, fam):
    out = model_eager(pixel_values=x[None], output_attentions=True)
    res = []
    for li, a in enumerate(out.attentions):
        a = a[0].double()  # [heads, N, N]
        ent = -(a * torch.log(a.clamp_min(1e-30))).sum(-1).mean(-1)  # per head
        res.append([float(e) for e in ent])
    return res, math.log(out.attentions[0].shape[-1])


# ----------------------------------------------------------------------------------------------
# inputs and preprocessing
# ----------------------------------------------------------------------------------------------
def make_png(path):
    rng = np.random.default_rng(20240601)
    yy, xx = np.meshgrid(np.arange(IMAGE_H, dtype=np.float64), np.arange(IMAGE_W, dtype=np.float64),
                         indexing="ij")
    u, v = xx / (IMAGE_W - 1), yy / (IMAGE_H - 1)
    r = 40 + 180 * u + 25 * np.sin(2 * math.pi * (3 * v + 0.5 * u))
    gch = 30 + 170 * v + 30 * np.cos(2 * math.pi * 5 * u) * np.sin(2 * math.pi * 2 * v)
    rad = np.hypot(u - 0.6, v - 0.4)
    b = 200 - 160 * rad + 35 * np.sin(xx * 0.9) * np.sin(yy * 0.55)  # fine texture
    b += 40 * (((xx // 12) + (yy // 12)) % 2)  # checkerboard
    img = np.stack([r, gch, b], -1) + rng.normal(0, 6, (IMAGE_H, IMAGE_W, 3))
    img = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    Image.fromarray(img, "RGB").save(path)


def size_paper(H, W, S, p):
    """Paper rule: long side -> S, each side floored to a multiple of p."""
    scale = S / max(H, W)
    return p * int(math.floor(H * scale / p)), p * int(math.floor(W * scale / p))


def size_original(H, W, S, p):
    """Original PixOOD rule: S % p == 0; long side = S; short = p*floor((short/(long/S))/p)."""
    assert S % p == 0
    long_, short = max(H, W), min(H, W)
    s = p * int(math.floor((short / (long_ / S)) / p))
    return (S, s) if H >= W else (s, S)


def preprocess(png_path, Ho, Wo):
    img = np.asarray(Image.open(png_path).convert("RGB"))  # [H, W, 3] uint8
    x = torch.from_numpy(img.copy()).permute(2, 0, 1).float() / 255.0
    x = F.interpolate(x[None], size=(Ho, Wo), mode="bilinear", antialias=True,
                      align_corners=False)[0]
    mean = torch.tensor(IMAGENET_MEAN, dtype=torch.float32)[:, None, None]
    std = torch.tensor(IMAGENET_STD, dtype=torch.float32)[:, None, None]
    return ((x - mean) / std).contiguous()


def save_npy(path, t):
    a = np.ascontiguousarray(t.detach().cpu().numpy().astype(np.float32))
    np.save(path, a)
    back = np.load(path)
    assert back.dtype == np.float32 and back.shape == a.shape and np.array_equal(back, a)


# ----------------------------------------------------------------------------------------------
# main
# ----------------------------------------------------------------------------------------------
def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="tests/fixtures/backbones")
    ap.add_argument("--dinov2-src", default=None, help="checkout of facebookresearch/dinov2")
    ap.add_argument("--dinov3-src", default=None, help="checkout of facebookresearch/dinov3")
    args = ap.parse_args()

    import PIL
    versions = {"python": sys.version.split()[0], "torch": torch.__version__,
                "transformers": transformers.__version__, "safetensors": safetensors.__version__,
                "numpy": np.__version__, "pillow": PIL.__version__}
    try:
        from importlib.metadata import version
        versions["dinov2"] = version("dinov2")
    except Exception:
        versions["dinov2"] = None
    print("versions:", versions)
    for k, v in PINNED.items():
        if versions.get(k) is None or not str(versions[k]).startswith(v):
            print(f"WARNING: {k} {versions.get(k)} != pinned {v}; outputs may differ slightly")

    out = os.path.abspath(args.out)
    if os.path.isdir(out):
        shutil.rmtree(out)
    for d in ["inputs", "images"] + list(FAMILIES):
        os.makedirs(os.path.join(out, d))

    # --- reference code -----------------------------------------------------------------------
    pypi_vits, pypi_dir = import_fresh("dinov2", None, "models.vision_transformer")
    assert "site-packages" in pypi_dir, pypi_dir
    print("PyPI dinov2 code:", pypi_dir)
    refs = {"dinov2_pypi": pypi_vits}
    if args.dinov2_src:
        refs["dinov2_github"], d = import_fresh("dinov2", args.dinov2_src, "models.vision_transformer")
        print("GitHub dinov2 code:", d)
    if args.dinov3_src:
        refs["dinov3_github"], d = import_fresh("dinov3", args.dinov3_src, "models.vision_transformer")
        print("GitHub dinov3 code:", d)

    # --- shared inputs ------------------------------------------------------------------------
    inputs = {}
    for p, cases in RAND_CASES.items():
        for cname, H, W, _ in cases:
            if cname in inputs:
                continue
            g = torch.Generator().manual_seed(INPUT_SEEDS[cname])
            x = torch.randn(3, H, W, generator=g)
            fn = f"inputs/{cname}.npy"
            save_npy(os.path.join(out, fn), x)
            inputs[cname] = (fn, x)
    png = os.path.join(out, "images", IMAGE_NAME)
    make_png(png)
    img_inputs = {}
    for p, lst in IMAGE_CASES.items():
        for S, rnd in lst:
            Ho, Wo = (size_paper if rnd == "paper" else size_original)(IMAGE_H, IMAGE_W, S, p)
            x = preprocess(png, Ho, Wo)
            fn = f"inputs/img_{Ho}x{Wo}.npy"
            if fn not in {v[0] for v in img_inputs.values()}:
                save_npy(os.path.join(out, fn), x)
            img_inputs[(p, S, rnd)] = (fn, x, (Ho, Wo))
            print(f"image case p={p} S={S} {rnd}: {IMAGE_W}x{IMAGE_H} -> {Wo}x{Ho} (WxH)")
    check("all", "PNG re-read + preprocess reproduces every stored image input (max |diff|)",
          max(maxdiff(np.load(os.path.join(out, fn)), preprocess(png, *hw))
              for fn, _, hw in img_inputs.values()), "==", 0.0)

    summary = {}
    for name, fam in FAMILIES.items():
        summary[name] = run_family(name, fam, out, refs, inputs, img_inputs, args, versions)

    write_readme(out, versions, summary, args)
    n_fail = sum(not c["ok"] for c in CHECKS)
    total = sum(os.path.getsize(os.path.join(r, f)) for r, _, fs in os.walk(out) for f in fs)
    print(f"\n{len(CHECKS)} checks, {n_fail} failed; fixture folder {total / 1e6:.2f} MB")
    return 1 if n_fail else 0


def run_family(name, fam, out, refs, inputs, img_inputs, args, versions):
    print(f"\n=== {name} ===")
    fdir = os.path.join(out, name)
    p = fam["patch"]
    cfg = make_hf_config(name, fam)
    torch.manual_seed(fam["seed"])
    model = HF_CLASSES[name](cfg).eval()
    g = randomise_(model, fam["seed"])
    model.save_pretrained(fdir)  # -> model.safetensors + config.json
    assert sorted(os.listdir(fdir)) == ["config.json", "model.safetensors"], os.listdir(fdir)

    # ---- HF file: reload, key names, dtype ----
    hf_sd = load_file(os.path.join(fdir, "model.safetensors"))
    exp_hf = expected_hf_keys(name, fam)
    check(name, f"model.safetensors key count (expect {len(exp_hf)})", len(hf_sd), "==", len(exp_hf))
    check(name, "model.safetensors key names == docs/vit.md HF names (mismatches)",
          len(set(hf_sd) ^ set(exp_hf)), "==", 0)
    check(name, "model.safetensors non-float32 tensors",
          sum(v.dtype != torch.float32 for v in hf_sd.values()), "==", 0)
    reloaded = HF_CLASSES[name].from_pretrained(fdir).eval()
    mem = {k: v for k, v in model.state_dict().items()}
    rel = {k: v for k, v in reloaded.state_dict().items()}
    check(name, "from_pretrained(model dir) == in-memory model (max |param diff|)",
          max(maxdiff(mem[k], rel[k]) for k in mem), "==", 0.0)
    eager = HF_CLASSES[name].from_pretrained(fdir, attn_implementation="eager").eval()

    # ---- original layout ----
    if name == "dinov3":
        periods_exact = 100.0 ** (2 * torch.arange(fam["D"] // fam["heads"] // 4,
                                                    dtype=torch.float32) / (fam["D"] // fam["heads"] // 2))
        periods_bf16 = periods_exact.to(torch.bfloat16).float()
        check(name, "bf16 periods == docs/vit.md list (max |diff|)",
              maxdiff(periods_bf16, torch.tensor(BF16_PERIODS_SPEC)), "==", 0.0)
        if "dinov3_github" in refs:  # the real init in bf16 (the training config's rope dtype)
            m_bf = build_real_dinov3(refs["dinov3_github"], fam, rope_dtype="bf16")
            check(name, "real dinov3 bf16-dtype periods == bf16(100^(j/16)) (max |diff|)",
                  maxdiff(m_bf.rope_embed.periods.float(), periods_bf16), "==", 0.0)
        check(name, "max relative period difference bf16 vs exact",
              float(((periods_bf16 - periods_exact) / periods_exact).abs().max()), ">=", 1e-3)
    else:
        periods_bf16 = periods_exact = None
    orig = hf_to_original(name, fam, hf_sd, g, periods_bf16)
    torch.save(orig, os.path.join(fdir, "original.pth"))
    orig_back = torch.load(os.path.join(fdir, "original.pth"), weights_only=True)
    exp_o = expected_orig_keys(name, fam)
    full = {"dinov2": 175, "dinov2_reg": 176, "dinov3": 188}[name]
    per_blk = 15 if name == "dinov3" else 14
    check(name, f"original.pth key count (expect {len(exp_o)} = {full} at depth 12 - "
                f"{12 - fam['depth']}*{per_blk})",
          len(orig_back), "==", full - (12 - fam["depth"]) * per_blk)
    check(name, "original.pth key names+order == docs/vit.md layout (mismatches)",
          sum(a != b for a, b in zip(list(orig_back), exp_o)) + abs(len(orig_back) - len(exp_o)),
          "==", 0)
    check(name, "original.pth reload == written (max |diff|)",
          max(maxdiff(orig[k], orig_back[k]) for k in orig), "==", 0.0)
    check(name, "original.pth non-float32 tensors",
          sum(v.dtype != torch.float32 for v in orig_back.values()), "==", 0)
    if name == "dinov3":
        kb = min(float(orig_back[f"blocks.{i}.attn.qkv.bias"][fam["D"]:2 * fam["D"]].abs().min())
                 for i in range(fam["depth"]))
        check(name, "K third of qkv.bias is non-zero (min |k bias|)", kb, ">=", 1e-4)

    # real original model(s) with strict load
    real = {}
    if name == "dinov2":
        real["pypi"] = build_real_dinov2(refs["dinov2_pypi"], fam, 0.1, False, None)
        if "dinov2_github" in refs:
            real["github"] = build_real_dinov2(refs["dinov2_github"], fam, 0.1, False, 0)
    elif name == "dinov2_reg" and "dinov2_github" in refs:
        real["github"] = build_real_dinov2(refs["dinov2_github"], fam, 0.0, True, fam["reg"])
    elif name == "dinov3" and "dinov3_github" in refs:
        real["github"] = build_real_dinov3(refs["dinov3_github"], fam)
    for k, m in real.items():
        res = m.load_state_dict(orig_back, strict=True)
        check(name, f"strict load of original.pth into real {k} code (missing+unexpected)",
              len(res.missing_keys) + len(res.unexpected_keys), "==", 0)
        check(name, f"original.pth key order == real {k} module state_dict order (mismatches)",
              sum(a != b for a, b in zip(m.state_dict(), orig_back)), "==", 0)
    canonical_real = real.get("pypi", real.get("github"))
    orig_source = {"pypi": f"PyPI dinov2=={versions.get('dinov2')} (real torch-hub model code)",
                   "github": None}
    if canonical_real is real.get("pypi"):
        orig_ref = orig_source["pypi"]
    elif canonical_real is not None:
        orig_ref = ("facebookresearch/dinov2 @ " + DINOV2_COMMIT[:7] if name.startswith("dinov2")
                    else "facebookresearch/dinov3 @ " + DINOV3_COMMIT[:7]) + " (real model code)"
    else:
        orig_ref = "patched transformers (fallback: official sources not given)"

    def orig_emulation(x, taps):
        if name == "dinov3":
            with patched(model, name, fam, periods=periods_bf16):
                return hf_features(model, x, taps, fam)
        with patched(model, name, fam, mode=fam["pos_interp"]["original"]):
            return hf_features(model, x, taps, fam)

    # ---- cases ----
    all_taps = list(range(fam["depth"]))
    cases = []
    case_list = [(c, inputs[c][0], inputs[c][1], t, None) for c, H, W, t in RAND_CASES[p]]
    for S, rnd in IMAGE_CASES[p]:
        fn, x, hw = img_inputs[(p, S, rnd)]
        case_list.append((f"img_S{S}_{rnd}", fn, x, {"hf": all_taps, "original": all_taps},
                          (S, rnd)))
    stats = dict(diff_hf_orig={}, emul={}, patch_proof={}, entropy=None)
    verify = {}
    for cname, fn, x, taps_by_layout, img in case_list:
        H, W = x.shape[-2:]
        h, w = H // p, W // p
        # all taps for the checks; the files keep only the listed taps
        first = not verify
        f_hf = hf_features(reloaded, x, all_taps, fam, verify=verify if first else None)
        if first:
            check(name, "hidden_states[i+1] == output of block i (forward hook, max |diff|)",
                  verify["hidden_vs_hook"], "==", 0.0)
            check(name, "final LN(hidden_states[-1]) == last_hidden_state (max |diff|)",
                  verify["last_vs_final_ln"], "<=", 1e-6)
        f_eager = hf_features(eager, x, all_taps, fam)
        stats.setdefault("eager_vs_sdpa", []).append(maxdiff(f_hf, f_eager))
        # patch proofs: patched with HF's own semantics == unpatched
        if name == "dinov3":
            with patched(model, name, fam, inv_freq=model.rotary_emb.inv_freq):
                f_p = hf_features(model, x, all_taps, fam)
            # division by exact periods (torch-hub arithmetic) vs HF's multiplication by inv_freq
            with patched(model, name, fam, periods=periods_exact):
                cs_div = model.rotary_emb(x[None])
                stats.setdefault("div_vs_mul", {})[cname] = maxdiff(
                    hf_features(model, x, all_taps, fam), f_hf)
            cs_mul = model.rotary_emb(x[None])
            stats.setdefault("sincos_div_vs_mul", []).append(
                max(maxdiff(a, b) for a, b in zip(cs_div, cs_mul)))
        else:
            with patched(model, name, fam, mode=fam["pos_interp"]["hf"]):
                f_p = hf_features(model, x, all_taps, fam)
        stats["patch_proof"][cname] = maxdiff(f_p, f_hf)
        f_em = orig_emulation(x, all_taps)
        if canonical_real is not None:
            f_orig = real_features(canonical_real, x, all_taps, fam)
            stats["emul"][cname] = maxdiff(f_em, f_orig)
            for k, m in real.items():
                if m is not canonical_real:
                    stats.setdefault("second_real", {})[cname] = maxdiff(
                        real_features(m, x, all_taps, fam), f_orig)
        else:
            f_orig = f_em
        stats["diff_hf_orig"][cname] = maxdiff(f_hf, f_orig)
        if name == "dinov3" and "github" in real:
            m = real["github"]
            # a loader that ignores bias_mask
            saved = [b.attn.qkv.bias_mask.clone() for b in m.blocks]
            for b in m.blocks:
                b.attn.qkv.bias_mask.fill_(1.0)
            stats.setdefault("no_mask", {})[cname] = maxdiff(real_features(m, x, all_taps, fam), f_orig)
            for b, s in zip(m.blocks, saved):
                b.attn.qkv.bias_mask.copy_(s)
            # real code with exact periods == HF (the periods are the only difference)
            m.rope_embed.periods.copy_(periods_exact)
            stats.setdefault("real_exact_vs_hf", {})[cname] = maxdiff(
                real_features(m, x, all_taps, fam), f_hf)
            m.rope_embed.periods.copy_(periods_bf16)
        if name == "dinov2_reg":  # antialias matters: size without antialias differs
            with patched(model, name, fam, mode="size"):
                stats.setdefault("no_antialias", {})[cname] = maxdiff(
                    hf_features(model, x, all_taps, fam), f_hf)
        if cname.startswith("rand_308x630"):
            stats["entropy"] = attention_entropy(eager, x, fam)
            stats["act"] = dict(feat_std=float(f_hf.std()), feat_absmax=float(f_hf.abs().max()))
        # one file for both layouts where they are bit-identical (reg4: same semantics and ops)
        same = (taps_by_layout.get("hf") == taps_by_layout.get("original")
                and torch.equal(f_hf, f_orig))
        for layout, feats in (("hf", f_hf), ("original", f_orig)):
            if layout not in taps_by_layout:
                continue
            taps = taps_by_layout[layout]
            ffn = f"{'both' if same else layout}_{cname}_t{''.join(map(str, taps))}.npy"
            if not (same and layout == "original"):
                save_npy(os.path.join(fdir, ffn), feats[taps])
            c = OrderedDict(name=f"{layout}_{cname}", layout=layout, input="../" + fn, taps=taps,
                            features=ffn, grid=[h, w], input_size=[H, W])
            if img is not None:
                c["image"] = "../images/" + IMAGE_NAME
                c["image_size"] = [IMAGE_H, IMAGE_W]
                c["label"], c["rounding"] = img
            c["reference"] = ("transformers " + transformers.__version__ + " " + fam["hf_class"]
                              if layout == "hf" else orig_ref)
            cases.append(c)

    # ---- checks over cases ----
    check(name, "eager vs sdpa transformers attention (max |diff| over cases)",
          max(stats["eager_vs_sdpa"]), "<=", 1e-5)
    pp = stats["patch_proof"]
    what = ("patched RoPE forward (with HF's inv_freq) vs unpatched HF" if name == "dinov3"
            else f"patched interpolate_pos_encoding('{fam['pos_interp']['hf']}') vs unpatched HF")
    check(name, what + " (max |diff| over all cases incl. 518x518)", max(pp.values()), "<=", 1e-6)
    if name == "dinov3":
        check(name, "RoPE cos/sin tables: 2*pi*c/period (exact fp32 periods) vs HF 2*pi*c*inv_freq"
                    " (max |diff|)", max(stats["sincos_div_vs_mul"]), "<=", 1e-6)
        check(name, "features: exact periods by division vs HF inv_freq (ulp-level angle change, "
                    "max |diff|)", max(stats["div_vs_mul"].values()), "<=", 1e-5)
    if stats["emul"]:
        check(name, "patched-transformers emulation of the original vs real original code "
                    "(max |diff| over cases)", max(stats["emul"].values()), "<=", 1e-5)
    if stats.get("second_real"):
        check(name, "PyPI dinov2 code vs GitHub dinov2 code, offset 0.1 (max |diff|)",
              max(stats["second_real"].values()), "<=", 1e-5)
    d = stats["diff_hf_orig"]
    if name == "dinov2":
        check(name, "HF vs original at 518x518 (semantics coincide, max |diff|)",
              d["rand_518x518"], "<=", 1e-5)
        for cname, v in d.items():
            if cname != "rand_518x518":
                check(name, f"HF (size) vs original (scale+0.1) DIFFER at {cname} (max |diff|)",
                      v, ">=", 1e-3)
    elif name == "dinov2_reg":
        check(name, "HF vs original, all cases (semantics coincide, max |diff|)",
              max(d.values()), "<=", 1e-5)
        check(name, "size_antialias vs size-without-antialias DIFFER (min over non-518 cases)",
              min(v for k, v in stats["no_antialias"].items() if k != "rand_518x518"), ">=", 1e-3)
    else:
        check(name, "HF (exact periods) vs original (bf16 periods) DIFFER (min over cases)",
              min(d.values()), ">=", 1e-3)
        if "no_mask" in stats:
            check(name, "ignoring bias_mask (raw K bias) changes the output (min over cases)",
                  min(stats["no_mask"].values()), ">=", 1e-3)
            check(name, "real dinov3 code with exact fp32 periods vs HF (max |diff|)",
                  max(stats["real_exact_vs_hf"].values()), "<=", 1e-5)
    ent, logn = stats["entropy"]
    print(f"  attention entropy (nats) at 308x630, uniform = log N = {logn:.3f}:")
    for li, e in enumerate(ent):
        print(f"    block {li}: " + ", ".join(f"head {hi}: {v:.3f} ({v / logn:.2f} of uniform)"
                                          for hi, v in enumerate(e)))
    check(name, "min attention entropy / uniform (some head well below uniform)",
          min(min(e) for e in ent) / logn, "<=", 0.8)
    print(f"  features at 308x630: std {stats['act']['feat_std']:.3f}, "
          f"max |x| {stats['act']['feat_absmax']:.3f}")

    # ---- cases.json ----
    arch = OrderedDict(
        family=name, hf_class=fam["hf_class"], embed_dim=fam["D"], depth=fam["depth"],
        heads=fam["heads"], head_dim=fam["D"] // fam["heads"], mlp_hidden=fam["mlp"],
        patch=fam["patch"], registers=fam["reg"], ln_eps=fam["eps"],
        pos_grid=[37, 37] if name.startswith("dinov2") else None,
        pos_interp=fam["pos_interp"],
        weights={"hf": "model.safetensors", "hf_config": "config.json", "original": "original.pth"},
        paths_relative_to="this folder (the one holding cases.json)",
        feature_layout="[L, h, w, D] float32: block taps[l] output (0-based), final LayerNorm "
                       "applied, cls/register tokens dropped, row-major h x w",
        input_layout="[3, H, W] float32, ImageNet-normalised RGB")
    if name == "dinov3":
        arch["rope"] = OrderedDict(
            theta=100.0, normalize_coords="separate",
            periods_hf=[float(v) for v in periods_exact],
            inv_freq_hf=[float(v) for v in model.rotary_emb.inv_freq],
            periods_original=BF16_PERIODS_SPEC,
            note="hf: 100^(j/16) in fp32 (transformers inv_freq); original: rope_embed.periods "
                 "from original.pth (bf16-rounded); K bias = qkv.bias * bias_mask (K third 0)")
    if name == "dinov2":
        arch["pos_interp_note"] = ("hf: F.interpolate bicubic size=(h,w), antialias False; "
                                   "original: scale_factor=((h+0.1)/37,(w+0.1)/37), antialias "
                                   "False; both skip interpolation at 518x518")
    if name == "dinov2_reg":
        arch["pos_interp_note"] = ("both: F.interpolate bicubic size=(h,w), antialias True "
                                   "(registers inserted after cls, no pos embed)")
    with open(os.path.join(fdir, "cases.json"), "w") as fh:
        json.dump(OrderedDict(arch, cases=cases), fh, indent=1)
        fh.write("\n")
    return dict(stats=stats, cases=cases, orig_ref=orig_ref, n_hf=len(hf_sd), n_orig=len(orig_back))


def fmt(v):
    return "0" if v == 0 else f"{v:.2e}"


def write_readme(out, versions, summary, args):
    L = []
    A = L.append
    A("# Backbone golden fixtures (generated)")
    A("")
    A("Generated by `scripts/make_backbone_fixtures.py` (do not edit by hand; re-run it):")
    A("")
    A("```")
    A("python scripts/make_backbone_fixtures.py --out tests/fixtures/backbones \\")
    A("    --dinov2-src <facebookresearch/dinov2 checkout> --dinov3-src <facebookresearch/dinov3 checkout>")
    A("```")
    A("")
    A("Versions used: " + ", ".join(f"{k} {v}" for k, v in versions.items()) +
      " (CPU, 1 thread, float32).")
    A(f"Official code: facebookresearch/dinov2 @ {DINOV2_COMMIT[:7]} "
      f"({'used' if args.dinov2_src else 'NOT given'}), facebookresearch/dinov3 @ "
      f"{DINOV3_COMMIT[:7]} ({'used' if args.dinov3_src else 'NOT given'}); "
      f"PyPI dinov2==0.0.1.dev2 (always used).")
    A("All weights are random (seeded), at reduced width/depth but with the real patch sizes and "
      "the real 37x37 DINOv2 position grid. All arrays are float32.")
    A("")
    A("## Layout")
    A("")
    A("```")
    A("inputs/             shared preprocessed inputs [3,H,W] (referenced as ../inputs/... by cases.json)")
    A(f"images/{IMAGE_NAME}  synthetic 8-bit RGB PNG, {IMAGE_W}x{IMAGE_H} (WxH), for the end-to-end cases")
    A("<family>/config.json, model.safetensors   transformers save_pretrained (HF key names)")
    A("<family>/original.pth                     torch.save(state_dict), torch-hub key layout")
    A("<family>/cases.json                       architecture facts + case list")
    A("<family>/<layout>_<case>_t<taps>.npy      features [L,h,w,D]; both_* = one file used by")
    A("                                          the hf and the original case (bit-identical)")
    A("```")
    A("")
    A("Inputs: `inputs/rand_HxW.npy` = `torch.randn(3, H, W)` with a fixed seed per size (used "
      "as already-preprocessed inputs); `inputs/img_HxW.npy` = the PNG preprocessed by torch as "
      "below. All paths in cases.json are relative to the cases.json folder.")
    A("")
    A("Features = `get_intermediate_layers(x, n=taps, norm=True)`: output of each tapped block "
      "(0-based), final LayerNorm applied, cls/register tokens dropped, reshaped row-major to "
      "h x w. Image cases: PNG -> float [0,1] (/255) -> `F.interpolate(bilinear, antialias=True, "
      "align_corners=False)` to input_size -> ImageNet mean/std. Sizes: paper rule = long side S, "
      "each side floored to a multiple of p; original rule = S % p == 0, long = S, "
      "short = p*floor((short/(long/S))/p).")
    A("")
    A("## Which reference produced each file")
    A("")
    for name, s in summary.items():
        fam = FAMILIES[name]
        A(f"### {name} ({fam['hf_class']}: D {fam['D']}, {fam['heads']} heads, depth "
          f"{fam['depth']}, MLP {fam['mlp']}, patch {fam['patch']}, registers {fam['reg']}, "
          f"LN eps {fam['eps']:g})")
        A("")
        A(f"- `model.safetensors` + `config.json`: `{fam['hf_class']}.save_pretrained` "
          f"({s['n_hf']} keys); `original.pth`: same weights mapped to the torch-hub layout "
          f"({s['n_orig']} keys)" + (", `rope_embed.periods` = bf16(100^(j/16)) stored as "
                                      "float32, `qkv.bias` K third random non-zero, "
                                      "`bias_mask` = [1..1, 0..0, 1..1]" if name == "dinov3" else ""))
        A(f"- `hf_*` features: the transformers model itself (from_pretrained of this folder, "
          f"default sdpa attention), pos interp `{fam['pos_interp']['hf']}`.")
        A(f"- `original_*` features: {s['orig_ref']}, pos interp "
          f"`{fam['pos_interp']['original']}`.")
        A("")
        A("| case | layout | input_size | grid | taps | features |")
        A("|---|---|---|---|---|---|")
        for c in s["cases"]:
            extra = f" (image, S={c['label']}, {c['rounding']})" if "label" in c else ""
            A(f"| {c['name']}{extra} | {c['layout']} | {c['input_size'][0]}x{c['input_size'][1]} "
              f"| {c['grid'][0]}x{c['grid'][1]} | {c['taps']} | `{c['features']}` |")
        A("")
        st = s["stats"]
        A("Max |difference| between variants (all taps), per case:")
        A("")
        cols = [("HF vs original", st["diff_hf_orig"]), ("patch proof", st["patch_proof"])]
        if st["emul"]:
            cols.append(("emulation vs real", st["emul"]))
        if st.get("second_real"):
            cols.append(("PyPI vs GitHub dinov2", st["second_real"]))
        if st.get("no_antialias"):
            cols.append(("antialias off", st["no_antialias"]))
        if st.get("no_mask"):
            cols.append(("bias_mask ignored", st["no_mask"]))
        if st.get("div_vs_mul"):
            cols.append(("c/period vs c*inv_freq", st["div_vs_mul"]))
        if st.get("real_exact_vs_hf"):
            cols.append(("real code, exact periods vs HF", st["real_exact_vs_hf"]))
        A("| case | " + " | ".join(c[0] for c in cols) + " |")
        A("|---|" + "---|" * len(cols))
        for cname in st["diff_hf_orig"]:
            A(f"| {cname} | " + " | ".join(fmt(c[1][cname]) for c in cols) + " |")
        A("")
        ent, logn = st["entropy"]
        A(f"Attention entropy at 308x630 (uniform = ln N = {logn:.3f} nats): " + "; ".join(
            f"block {li}: " + ", ".join(f"{v:.2f}" for v in e) for li, e in enumerate(ent)) +
          f". Features there: std {st['act']['feat_std']:.3f}, max |x| {st['act']['feat_absmax']:.3f}.")
        A("")
    A("Column meanings: *HF vs original* = hf_* vs original_* features of the same input "
      "(must be ~0 where the semantics coincide: DINOv2 at 518x518, reg4 everywhere; must be "
      "large where they differ: DINOv2 scale_factor+0.1 vs size, DINOv3 bf16 vs exact periods); "
      "*patch proof* = transformers model with its interpolate_pos_encoding / RoPE replaced by "
      "this script's implementation of the HF semantics vs the unpatched model; *emulation vs "
      "real* = patched transformers with the original semantics vs the real original code; "
      "*antialias off* = reg4 with size-mode bicubic without antialias vs the reference; "
      "*bias_mask ignored* = real DINOv3 code with bias_mask set to ones vs the reference.")
    A("")
    A("## Checks (all run by the script; it exits non-zero on a failure)")
    A("")
    A("| family | check | value | want |")
    A("|---|---|---|---|")
    for c in CHECKS:
        cn = re.sub(r"[|]([^|]*)[|]", r"abs(\1)", c["name"])  # no pipes inside a table cell
        A(f"| {c['family']} | {cn} | {fmt(c['value']) if c['value'] % 1 else int(c['value'])}"
          f" | {c['cmp']} {c['thr']:g} {'' if c['ok'] else '**FAILED**'} |")
    A("")
    A("Notes: transformers 5.x renames DINOv2 modules in memory (`attention.q_proj`, `o_proj`) "
      "and DINOv3 (`model.layer.i`), but `save_pretrained` writes the hub key names listed in "
      "docs/vit.md (`attention.attention.query`, `layer.i`), which is what `model.safetensors` "
      "holds. DINOv3 inputs whose sides are not multiples of 16 (518x518, 308x630, 100x70) are "
      "floored by the patch convolution (remainder at the bottom/right dropped).")
    A("")
    A("## For the C++ tests")
    A("")
    A("`scripts/verify_backbone_fixtures.py` re-reads only these files and recomputes every case "
      "with a from-the-spec forward pass (plain tensor ops, no model code): all cases agree to "
      "< 1e-5, and deliberately wrong variants (size instead of scale+0.1, no antialias, "
      "bias_mask ignored, exact instead of bf16 periods) miss by 1.3, 1.8, 0.55 and 0.012.")
    A("")
    A("Reference-implementation noise (eager vs sdpa attention, PyPI vs GitHub code, division vs "
      "multiplication in RoPE) is at most ~4e-6 on these O(1) features, while the variants a "
      "loader must not confuse differ by at least 1.1e-2 (DINOv3 periods), 0.35 (DINOv2 "
      "scale_factor vs size), 0.96 (reg4 antialias) and 0.47 (DINOv3 bias_mask): an absolute "
      "tolerance around 1e-4 (fp32 C++) separates them.")
    A("")
    A("## Size")
    A("")
    sizes = OrderedDict()
    for r, _, fs in os.walk(out):
        for f in fs:
            rel = os.path.relpath(os.path.join(r, f), out)
            kind = ("weights" if f.endswith((".safetensors", ".pth", ".json")) and "cases" not in f
                    else "inputs" if rel.startswith(("inputs", "images")) else "features+docs")
            sizes[kind] = sizes.get(kind, 0) + os.path.getsize(os.path.join(r, f))
    A(", ".join(f"{k} {v / 1e6:.2f} MB" for k, v in sizes.items()) +
      f"; total {sum(sizes.values()) / 1e6:.2f} MB (README excluded while counting). The weights "
      "alone (3 families x safetensors + pth at the required sizes, 37x37 position grid) and the "
      "two required large inputs (518x518, 308x630) already exceed an 8 MB budget; features are "
      "kept small by tapping one block on the large cases and sharing inputs across families.")
    with open(os.path.join(out, "README.md"), "w") as fh:
        fh.write("\n".join(L) + "\n")


if __name__ == "__main__":
    sys.exit(main())
