#!/usr/bin/env python3
"""Converts an original PixOOD experiment (github.com/vojirt/PixOOD) into a pixood `.pixood` model file.

Needs (PyPI): torch, numpy, scipy, safetensors, pyyaml. Made and tested with torch==2.15.0, numpy==2.4.6,
scipy==1.17.1, safetensors==0.8.0, pyyaml==6.0.4 (python 3.11); any recent versions should do.

Works with Debian's python3-torch 1.13 too: the checkpoints are unpickled here (the zip's data.pkl with Python's
pickle, tensors rebuilt from data/<key> with NumPy), not by torch.load, whose pickle_module argument torch 1.13
ignores when weights_only=False. Missing or too old packages are reported up front (scripts/script_deps.py).

TRUST: the original's checkpoint-latest.pth pickles Python objects (scipy interp1d tables, SimpleNamespace,
the original's k-means classes), so it is unpickled with Python's pickle module, and unpickling a file can
run arbitrary code. Convert only experiments you made yourself or otherwise trust. (The original's own classes
are replaced by inert stand-ins while loading, so none of the experiment's code is imported.)

What is read (docs/convert.md has the details):
  DIR/parameters.yaml            MODEL.NUM_CLASSES, EMB_SIZE, PATCH_SIZE, NET, TAU_NORM, MAHALANOBIS_DIST;
                                 INPUT.IMG_SIZE, NORM_MEAN, NORM_STD; EXPERIMENT.OUT_DIR, NAME; DATASET.TRAIN
  backbone config                OUT_DIR/code/config/dinov2_vit_l.yaml (as grood.py reads it; OUT_DIR relative
                                 to DIR), else DIR/code/config/dinov2_vit_l.yaml: MODEL.MULTISCALE (taps),
                                 ARCH, EMB_SIZE, NUM_CLASSES, PATCH_SIZE, FEATURE_RESIZE_FACTOR
  DIR/checkpoints/checkpoint-latest.pth   custom_data: knn_model[c].clusters (prototypes), n_p_model (class
                                 means/covs, OOD means/covs, interp_fnc tables); state_dict model.decoder.*
                                 if present (it would override the backbone checkpoint's, as in the original)
  checkpoint-backbone.pth        state_dict decoder.0.{weight,bias}, decoder.2.{weight,bias} (1x1 convs);
                                 DIR/checkpoints/ or OUT_DIR/checkpoints/
  --backbone FILE                the torch-hub DINOv2 weights (.pth) or a safetensors file (either layout)
"""

import argparse
import hashlib
import json
import math
import os
import pickle
import re
import sys
import tempfile
import zipfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from script_deps import require  # noqa: E402

# The third-party packages are imported after the arguments are parsed (import_dependencies), so that --help
# and argument errors work without them.
np = scipy = torch = yaml = SafetensorError = load_safetensors = save_safetensors = multivariate_normal = None


def import_dependencies():
    global np, scipy, torch, yaml, SafetensorError, load_safetensors, save_safetensors, multivariate_normal
    require(os.path.basename(__file__), "numpy>=1.22", "scipy>=1.8", "torch>=1.13", "yaml", "safetensors>=0.3")
    import numpy as np  # noqa: F811
    import scipy  # noqa: F811
    import torch  # noqa: F811
    import yaml  # noqa: F811
    from safetensors import SafetensorError  # noqa: F811
    from safetensors.torch import load_file as load_safetensors  # noqa: F811
    from safetensors.torch import save_file as save_safetensors  # noqa: F811
    from scipy.stats import multivariate_normal  # noqa: F811

SCHEMA_VERSION = 1
LUT_NODES = 200
DEFAULT_TABLE_MAX_ERROR = 1e-5
ORIGINAL_PACKAGES = ("helpers", "net", "config", "dataloaders")  # the original code base's top-level packages
CITYSCAPES = ["road", "sidewalk", "building", "wall", "fence", "pole", "traffic light", "traffic sign",
              "vegetation", "terrain", "sky", "person", "rider", "car", "truck", "bus", "train", "motorcycle",
              "bicycle"]
# torch-hub DINOv2 names -> (width, depth, heads, registers)
HUB_ARCHS = {"dinov2_vits14": (384, 12, 6, 0), "dinov2_vitb14": (768, 12, 12, 0), "dinov2_vitl14": (1024, 24, 16, 0),
             "dinov2_vitg14": (1536, 40, 24, 0), "dinov2_vits14_reg": (384, 12, 6, 4),
             "dinov2_vitb14_reg": (768, 12, 12, 4), "dinov2_vitl14_reg": (1024, 24, 16, 4),
             "dinov2_vitg14_reg": (1536, 40, 24, 4)}
# code/config/defaults.py (get_cfg_defaults) for the keys read here
CFG_DEFAULTS = {"MODEL": {"EMB_SIZE": 512, "NUM_CLASSES": 10, "PATCH_SIZE": 14, "FEATURE_RESIZE_FACTOR": 1,
                          "TAU_NORM": False, "FILENAME": "", "NET": ""},
                "EXPERIMENT": {"OUT_DIR": None, "NAME": None}, "INPUT": {}, "DATASET": {}}


def fail(msg):
    sys.exit(f"error: {msg}")


def note(msg):
    print(f"note: {msg}", file=sys.stderr)


# ----------------------------------------------------------------------------------------------------------------
# Loading the original's pickles
# ----------------------------------------------------------------------------------------------------------------
class OriginalObject:
    """Inert stand-in for an instance of a class of the original code base (its attributes only)."""
    original_class = "?"

    def __setstate__(self, state):
        if isinstance(state, tuple) and len(state) == 2:  # (dict, slots)
            state = {**(state[0] or {}), **(state[1] or {})}
        self.__dict__.update(state)


_STUBS = {}


def stub_class(module, name):
    key = f"{module}.{name}"
    if key not in _STUBS:
        _STUBS[key] = type(name, (OriginalObject,), {"original_class": key, "__module__": "original." + module})
    return _STUBS[key]


class _Unpickler(pickle.Unpickler):
    def find_class(self, module, name):
        if module.split(".")[0] in ORIGINAL_PACKAGES:
            return stub_class(module, name)
        try:
            return super().find_class(module, name)
        except (ImportError, AttributeError):
            # pickles from older NumPy / SciPy name modules that were renamed since
            for old, new in (("numpy.core", "numpy._core"), ("scipy.interpolate.interpolate",
                                                              "scipy.interpolate._interpolate")):
                if module == old or module.startswith(old + "."):
                    return super().find_class(new + module[len(old):], name)
            raise


# Storage types of torch.save's persistent ids -> NumPy dtypes (BFloat16 has none: read as uint16, viewed later).
_STORAGE_DTYPES = {"DoubleStorage": "<f8", "FloatStorage": "<f4", "HalfStorage": "<f2", "BFloat16Storage": "<u2",
                   "LongStorage": "<i8", "IntStorage": "<i4", "ShortStorage": "<i2", "CharStorage": "i1",
                   "ByteStorage": "u1", "BoolStorage": "?"}


class _StorageType:
    def __init__(self, name):
        self.name = name


class _Storage:
    def __init__(self, array, bf16):
        self.array, self.bf16 = array, bf16


def _rebuild_tensor_v2(storage, offset, size, stride, requires_grad=False, backward_hooks=None, metadata=None):
    a = storage.array
    if any(n == 0 for n in size):
        out = np.zeros(tuple(size), dtype=a.dtype)
    else:
        out = np.lib.stride_tricks.as_strided(a[offset:], shape=tuple(size),
                                              strides=tuple(s * a.itemsize for s in stride)).copy()
    out = np.ascontiguousarray(out)
    if storage.bf16:  # torch.from_numpy takes no uint16 (torch 1.13): reinterpret as int16, then as bfloat16
        return torch.from_numpy(out.view(np.int16)).view(torch.bfloat16)
    return torch.from_numpy(out)


def _rebuild_parameter(data, requires_grad=False, backward_hooks=None, state=None):
    return data


class _ZipUnpickler(_Unpickler):
    """data.pkl of a torch.save zip, its tensors rebuilt from data/<key> with NumPy: this needs nothing from
    torch.load, whose pickle_module argument torch 1.13 ignores when weights_only=False (it then imports the
    original's packages, 'helpers', ... and fails)."""

    def __init__(self, f, zf, prefix):
        super().__init__(f)
        self.zf, self.prefix, self.storages = zf, prefix, {}

    def find_class(self, module, name):
        if module == "torch._utils" and name == "_rebuild_tensor_v2":
            return _rebuild_tensor_v2
        if module == "torch._utils" and name in ("_rebuild_parameter", "_rebuild_parameter_with_state"):
            return _rebuild_parameter
        if module in ("torch", "torch.storage") and name in _STORAGE_DTYPES:
            return _StorageType(name)
        return super().find_class(module, name)

    def persistent_load(self, pid):
        if not (isinstance(pid, tuple) and len(pid) == 5 and pid[0] == "storage"):
            raise pickle.UnpicklingError(f"unsupported persistent id {pid!r}")
        _, stype, key, _location, _numel = pid
        name = stype.name if isinstance(stype, _StorageType) else getattr(stype, "__name__", str(stype))
        if name not in _STORAGE_DTYPES:
            raise pickle.UnpicklingError(f"unsupported storage type {name}")
        if key not in self.storages:
            raw = self.zf.read(f"{self.prefix}/data/{key}")
            self.storages[key] = _Storage(np.frombuffer(raw, dtype=_STORAGE_DTYPES[name]), name == "BFloat16Storage")
        return self.storages[key]


def load_pickled_checkpoint(path, what):
    if not os.path.isfile(path):
        fail(f"{what} {path} does not exist")
    try:
        if not zipfile.is_zipfile(path):
            fail(f"{what} {path} is not a torch.save zip (saved by PyTorch < 1.6?); re-save it with a recent "
                 "PyTorch: torch.save(torch.load(path), new_path)")
        with zipfile.ZipFile(path) as zf:
            pkls = [n for n in zf.namelist() if n.count("/") == 1 and n.endswith("/data.pkl")]
            if len(pkls) != 1:
                fail(f"{what} {path}: expected one <archive>/data.pkl entry, found {len(pkls)}")
            with zf.open(pkls[0]) as f:
                return _ZipUnpickler(f, zf, pkls[0].split("/")[0]).load()
    except (pickle.UnpicklingError, EOFError, ImportError, AttributeError, ValueError, KeyError,
            zipfile.BadZipFile) as e:
        fail(f"{what} {path} could not be loaded: {type(e).__name__}: {e}")


def expect_key(d, key, where):
    if not isinstance(d, dict):
        fail(f"{where} is a {type(d).__name__}, expected a dict")
    if key not in d:
        fail(f"{where} has no key '{key}' (keys: {', '.join(map(str, d.keys())) or 'none'})")
    return d[key]


def attr(obj, name, where):
    d = getattr(obj, "__dict__", None)
    if d is None or name not in d:
        fail(f"{where} ({type(obj).__name__}) has no attribute '{name}'")
    return d[name]


def clean_state_dict(sd, where):
    if not isinstance(sd, dict):
        fail(f"{where}: 'state_dict' is a {type(sd).__name__}, expected a dict")
    # torch.compile's prefix, removed by the original's loaders (Saver.load_checkpoint, PixOOD.__init__)
    return {k.replace("_orig_mod.", ""): v for k, v in sd.items()}


# ----------------------------------------------------------------------------------------------------------------
# Configuration
# ----------------------------------------------------------------------------------------------------------------
def read_yaml(path, what):
    if not os.path.isfile(path):
        fail(f"{what} {path} does not exist")
    with open(path) as f:
        try:
            cfg = yaml.safe_load(f)
        except yaml.YAMLError as e:
            fail(f"{what} {path} is not valid YAML: {e}")
    if not isinstance(cfg, dict):
        fail(f"{what} {path} is not a YAML mapping")
    return cfg


def cfg_get(cfg, section, key, path, required=True):
    sec = cfg.get(section) or {}
    if key in sec:
        return sec[key]
    if key in CFG_DEFAULTS.get(section, {}):
        return CFG_DEFAULTS[section][key]
    if required:
        fail(f"{path}: missing {section}.{key}")
    return None


def resolve_out_dir(exp_dir, cfg):
    out = cfg_get(cfg, "EXPERIMENT", "OUT_DIR", "parameters.yaml", required=False)
    if not out or out == "None":
        return None
    return out if os.path.isabs(out) else os.path.normpath(os.path.join(exp_dir, out))


def first_existing(cands):
    for c in cands:
        if c and os.path.isfile(c):
            return c
    return None


def block_ids(multiscale, path):
    """DINOv2NetMultiScale.__init__: an int n means blocks 23, 22, ..., 24 - n; a list is taken as is."""
    if isinstance(multiscale, bool) or not isinstance(multiscale, (int, list)):
        fail(f"{path}: MODEL.MULTISCALE must be an int or a list of block ids, got {multiscale!r}")
    ids = [23 - i for i in range(multiscale)] if isinstance(multiscale, int) else list(multiscale)
    if not ids or not all(isinstance(i, int) and not isinstance(i, bool) for i in ids):
        fail(f"{path}: MODEL.MULTISCALE {multiscale!r} gives no integer block ids")
    if len(set(ids)) != len(ids):
        fail(f"{path}: MODEL.MULTISCALE {ids} repeats a block (DINOv2's get_intermediate_layers asserts on that)")
    # get_intermediate_layers returns the blocks in the order the network runs them: ascending
    return sorted(ids)


# ----------------------------------------------------------------------------------------------------------------
# Backbone
# ----------------------------------------------------------------------------------------------------------------
def load_backbone(path):
    if not os.path.isfile(path):
        fail(f"--backbone {path} does not exist")
    with open(path, "rb") as f:
        head = f.read(9)
    if head[:2] == b"PK" or head[:1] == b"\x80":
        try:  # the torch-hub weights are a plain state_dict: no need to trust this one
            sd = torch.load(path, map_location="cpu", weights_only=True)
        except (pickle.UnpicklingError, RuntimeError, EOFError, ValueError) as e:
            fail(f"--backbone {path}: not a plain tensor checkpoint ({type(e).__name__}: {e})")
    elif len(head) == 9 and head[8:9] == b"{":
        try:
            sd = load_safetensors(path)
        except (OSError, ValueError, RuntimeError, SafetensorError) as e:
            fail(f"--backbone {path}: not a valid safetensors file ({e})")
    else:
        fail(f"--backbone {path}: neither a PyTorch checkpoint (zip or pickle) nor a safetensors file")
    if not isinstance(sd, dict) or not sd or not all(isinstance(v, torch.Tensor) for v in sd.values()):
        fail(f"--backbone {path}: expected a flat state_dict of tensors (the torch-hub weights file)")
    for key, layout in (("patch_embed.proj.weight", "torch-hub"),
                        ("embeddings.patch_embeddings.projection.weight", "huggingface")):
        if key in sd:
            w = sd[key]
            break
    else:
        fail(f"--backbone {path}: no patch embedding ('patch_embed.proj.weight' or "
             "'embeddings.patch_embeddings.projection.weight'): not a DINOv2 checkpoint")
    depth = sum(1 for k in sd if re.search(r"(^|\.)norm1\.weight$", k))
    registers = 0
    for k in ("register_tokens", "embeddings.register_tokens"):
        if k in sd:
            registers = int(sd[k].shape[1])
    return sd, dict(layout=layout, width=int(w.shape[0]), patch=int(w.shape[-1]), depth=depth, registers=registers)


def backbone_heads(args, arch, info):
    if args.heads:
        return args.heads, "--heads"
    cfg = os.path.join(os.path.dirname(os.path.abspath(args.backbone)), "config.json")
    if os.path.isfile(cfg):
        with open(cfg) as f:
            try:
                h = json.load(f).get("num_attention_heads")
            except json.JSONDecodeError:
                h = None
        if isinstance(h, int) and h > 0:
            return h, "config.json beside the backbone"
    for name, (w, _, h, _) in HUB_ARCHS.items():
        if w == info["width"] and (name == arch or arch not in HUB_ARCHS):
            return h, f"the torch-hub architecture of width {w}"
    return 0, "unknown"


# ----------------------------------------------------------------------------------------------------------------
# Decoder
# ----------------------------------------------------------------------------------------------------------------
def decoder_layers(sd, prefix, where, in_dim, classes):
    """dinov2.py DINOv2NetMultiScaleBaseline.decoder = Sequential(Conv2d(LD, LD, 1), GELU(), Conv2d(LD, C, 1))."""
    keys = sorted(k[len(prefix):] for k in sd if k.startswith(prefix))
    want = ["0.bias", "0.weight", "2.bias", "2.weight"]
    if keys != want:
        fail(f"{where}: decoder keys {[prefix + k for k in keys]} are not the original's "
             f"{[prefix + k for k in want]} (Conv2d, GELU, Conv2d)")
    layers = []
    for i, act in ((0, "gelu"), (2, "none")):
        w, b = sd[f"{prefix}{i}.weight"], sd[f"{prefix}{i}.bias"]
        if w.dim() != 4 or tuple(w.shape[2:]) != (1, 1):
            fail(f"{where}: {prefix}{i}.weight has shape {list(w.shape)}, expected a 1x1 conv [out, in, 1, 1]")
        if b.shape != (w.shape[0],):
            fail(f"{where}: {prefix}{i}.bias has shape {list(b.shape)}, expected [{w.shape[0]}]")
        layers.append((w[:, :, 0, 0].float().contiguous(), b.float().contiguous(), act))
    (w0, _, _), (w2, _, _) = layers
    if w0.shape[1] != in_dim:
        fail(f"{where}: the decoder takes {w0.shape[1]} channels but the taps give {in_dim}")
    if w2.shape[1] != w0.shape[0]:
        fail(f"{where}: decoder layer shapes do not chain ({list(w0.shape)} then {list(w2.shape)})")
    if w2.shape[0] != classes:
        fail(f"{where}: the decoder outputs {w2.shape[0]} classes, MODEL.NUM_CLASSES is {classes}")
    return layers


# ----------------------------------------------------------------------------------------------------------------
# Prototypes
# ----------------------------------------------------------------------------------------------------------------
def prototypes_of(custom, classes, emb_size, where):
    knn = expect_key(custom, "knn_model", f"{where} custom_data")
    if not isinstance(knn, (list, tuple)) or len(knn) != classes:
        fail(f"{where}: custom_data['knn_model'] must be a list of {classes} OnlineKMeans, got "
             f"{type(knn).__name__} of length {len(knn) if hasattr(knn, '__len__') else '?'}")
    out = []
    for c, k in enumerate(knn):
        w = f"{where}: knn_model[{c}]"
        cls = getattr(k, "original_class", type(k).__name__)
        if not cls.endswith("OnlineKMeans"):
            fail(f"{w} is a {cls}, expected helpers.kmeans.OnlineKMeans")
        if attr(k, "mahalanobis_dist", w):
            fail(f"{w}: Mahalanobis distances (MODEL.MAHALANOBIS_DIST) are not supported")
        if k.__dict__.get("normalize_by_tau", False):
            fail(f"{w}: distances divided by tau (MODEL.TAU_NORM) are not supported")
        mu = attr(k, "clusters", w)
        if not isinstance(mu, torch.Tensor) or mu.dim() != 2 or mu.shape[0] < 1 or mu.shape[1] != emb_size:
            fail(f"{w}.clusters must be a [K >= 1, {emb_size}] tensor, got "
                 f"{list(mu.shape) if isinstance(mu, torch.Tensor) else type(mu).__name__}")
        mu = mu.float().contiguous()
        if not torch.isfinite(mu).all():
            fail(f"{w}.clusters has non-finite entries")
        out.append(mu)
    return out


def check_against_kmeans(custom, protos):
    """The valid, de-whitened centres of a DiffKMeansMultiClassv2 (fit_nm_model) == knn_model's clusters?"""
    models = custom.get("kmeans_mc_models")
    if not isinstance(models, (list, tuple)) or not models:
        return "no kmeans_mc_models in custom_data: not cross-checked"
    for i, m in enumerate(models):
        try:
            params, buffers = m.__dict__["_parameters"], m.__dict__["_buffers"]
            mu_w, ra, rb = params["_mu"], params["running_assignment"], params["running_batchsize"]
            med, std = buffers["norm_data_med"], buffers["norm_data_std"]
            thr_ = m.__dict__["reset_assignment_thr_"]
        except (KeyError, AttributeError, TypeError):
            return f"kmeans_mc_models[{i}] is not a DiffKMeansMultiClassv2: not cross-checked"
        with torch.no_grad():
            thr = (rb / mu_w.shape[1]) * thr_                       # reset_assignment_thr
            valid = ra > thr[:, None].tile(1, ra.shape[1])          # mu_valid
            mu = (mu_w * std[None, :]) + med[None, :]               # mu (de-whitened)
            if len(protos) == mu.shape[0] and all(
                    torch.equal(mu[c, valid[c]].float(), p) for c, p in enumerate(protos)):
                return f"equal to kmeans_mc_models[{i}]'s valid de-whitened centres (mu[c, mu_valid[c]])"
    note("knn_model's prototypes match no kmeans_mc_models entry's valid de-whitened centres; using knn_model")
    return "matches no kmeans_mc_models entry (knn_model used, as the original's inference does)"


# ----------------------------------------------------------------------------------------------------------------
# The N-P model and its tables
# ----------------------------------------------------------------------------------------------------------------
def np_model_of(custom, classes, where):
    npm = expect_key(custom, "n_p_model", f"{where} custom_data")
    w = f"{where}: n_p_model"
    fields = {}
    for name in ("class_means", "class_covs", "ood_estimate_means", "ood_estimate_covs", "interp_fnc"):
        v = attr(npm, name, w)
        if not isinstance(v, (list, tuple)) or len(v) != classes:
            fail(f"{w}.{name} must be a list of {classes} entries, got {type(v).__name__} of length "
                 f"{len(v) if hasattr(v, '__len__') else '?'}")
        fields[name] = list(v)
    means = np.array([np.asarray(m, np.float64).reshape(2) for m in fields["class_means"]])
    covs = np.array([np.asarray(c, np.float64).reshape(2, 2) for c in fields["class_covs"]])
    ood_means = [np.asarray(m, np.float64).reshape(2) for m in fields["ood_estimate_means"]]
    ood_covs = [np.asarray(c, np.float64).reshape(2, 2) for c in fields["ood_estimate_covs"]]
    for c in range(classes):
        if np.any(ood_means[c] != 0):
            fail(f"{w}.ood_estimate_means[{c}] = {ood_means[c]}: the format's OOD reference has mean (0, 0)")
        if not np.array_equal(ood_covs[c], ood_covs[0]):
            fail(f"{w}.ood_estimate_covs differ between classes 0 and {c}: the format stores one OOD reference")
    for c, cov in enumerate(list(covs) + [ood_covs[0]]):
        what = f"class_covs[{c}]" if c < classes else "ood_estimate_covs[0]"
        if not np.all(np.isfinite(cov)) or cov[0, 1] != cov[1, 0] or np.linalg.eigvalsh(cov)[0] <= 0:
            fail(f"{w}.{what} = {cov.tolist()} is not a finite symmetric positive-definite covariance")
    if not np.all(np.isfinite(means)):
        fail(f"{w}.class_means has non-finite entries")
    return fields, means, covs, ood_covs[0]


def clean_breakpoints(x, y, where):
    """The finite, positive, strictly increasing breakpoints of the original's walk (what build_calibration_table
    in src/model/np_params.cpp keeps): the walk ends with the nodes whose r is +inf or NaN (p_ood underflow), which
    only affect lookups at r = +inf, where pixood returns the last finite y; an x == 0 (only if 0.5 * the smallest
    positive r underflows) is dropped; equal x are merged keeping the later y (the value right of the point, as
    np.interp uses it)."""
    fin = np.isfinite(x)
    stats = {"points": int(np.sum(fin)), "dropped_nonfinite": int(np.sum(~fin))}
    if not np.all(fin[:np.sum(fin)]):
        fail(f"{where}: non-finite breakpoints among the finite ones (the table is not sorted)")
    x, y = x[fin], y[fin]
    zero = x <= 0
    stats["dropped_zero"] = int(np.sum(zero))
    x, y = x[~zero], y[~zero]
    if np.any(np.diff(x) < 0):
        fail(f"{where}: breakpoints are not sorted")
    last = np.append(x[1:] != x[:-1], True)
    stats["merged_equal"] = int(np.sum(~last))
    x, y = x[last], y[last]
    if x.shape[0] == 0:
        fail(f"{where}: no finite breakpoint")
    if np.any(np.diff(y) < 0) or y[0] < 0 or y[-1] > 1 + 1e-9:
        fail(f"{where}: y is not nondecreasing in [0, 1]")
    return x, y, stats


def table_of(interp, where):
    """interp1d([0] + x + [inf], [0] + y + [1]) -> the finite breakpoints (x, y) and what was dropped."""
    cls = type(interp).__name__
    d = getattr(interp, "__dict__", {})
    if cls != "interp1d" or "x" not in d:
        fail(f"{where} is a {cls}, expected a scipy.interpolate.interp1d")
    kind = d.get("_kind", d.get("kind"))
    if kind != "linear":
        fail(f"{where}: interp1d kind {kind!r}, expected 'linear'")
    x = np.asarray(d["x"], np.float64).reshape(-1)
    y = d.get("y", d.get("_y"))
    y = np.asarray(y, np.float64).reshape(-1)
    if x.shape != y.shape or x.shape[0] < 3:
        fail(f"{where}: x and y of {x.shape} and {y.shape} points: not the original's table")
    if x[0] != 0 or y[0] != 0:
        fail(f"{where}: the table does not start at (0, 0) (starts at ({x[0]}, {y[0]}))")
    inf_at = np.nonzero(np.isposinf(x))[0]
    if inf_at.size == 0 or not np.any(y[inf_at] == 1.0):
        fail(f"{where}: the table has no (+inf, 1) end point: not the original's table")
    x, y, stats = clean_breakpoints(x[1:], y[1:], where)
    stats["dropped_nonfinite"] -= 1  # the appended (+inf, 1)
    return x, y, stats


def compact_table(x, y, max_error):
    """compact_table of src/model/np_params.cpp (greedy cone), vectorised in blocks; same arithmetic, same result.
    From the anchor, scan forward keeping the cone of slopes within max_error of every point passed; the
    farthest point whose own slope lies in the cone becomes the next anchor. The last point is always kept."""
    e = max_error * (1 - 1e-3)  # slack for the interpolation's own rounding
    n = x.shape[0]
    keep = []
    ax = ay = 0.0
    i = 0
    while i < n:
        lo, hi, best, j0, block = -np.inf, np.inf, i, i, 64
        while True:
            j1 = min(n, j0 + block)
            dx = x[j0:j1] - ax
            s = (y[j0:j1] - ay) / dx
            lo_inc = np.maximum(lo, np.maximum.accumulate((y[j0:j1] - e - ay) / dx))
            hi_inc = np.minimum(hi, np.minimum.accumulate((y[j0:j1] + e - ay) / dx))
            lo_before = np.concatenate(([lo], lo_inc[:-1]))
            hi_before = np.concatenate(([hi], hi_inc[:-1]))
            inside = (s >= lo_before) & (s <= hi_before)
            closed = np.nonzero(lo_inc > hi_inc)[0]
            stop = closed[0] if closed.size else j1 - j0 - 1
            cand = np.nonzero(inside[:stop + 1])[0]
            if cand.size:
                best = j0 + int(cand[-1])
            if closed.size or j1 == n:
                break
            lo, hi, j0, block = lo_inc[-1], hi_inc[-1], j1, block * 2
        keep.append(best)
        ax, ay = x[best], y[best]
        i = best + 1
    keep = np.array(keep)
    return x[keep], y[keep]


def table_deviation(x, y, xc, yc):
    """max |F_compact - F_full| over the full breakpoints (both linear between them, both flat beyond the last)."""
    return float(np.max(np.abs(np.interp(x, np.concatenate(([0.0], xc)), np.concatenate(([0.0], yc))) - y)))


# ----------------------------------------------------------------------------------------------------------------
# The calibration grid's M (not stored by the original) and the LUT
# ----------------------------------------------------------------------------------------------------------------
def grid_nodes(M, n):
    """estimate_neyman_pearson_task's grid: logit axis linspace(-M - 5, M + 5), sim axis linspace(0, 1), sim-major.
    (NumPy 1.x, which the original ran on, computes -M - 5 of the float32 max in float64.)"""
    la = np.linspace(-M - 5, M + 5, num=n)
    sa = np.linspace(0.0, 1, num=n)
    return np.stack(np.meshgrid(la, sa), axis=-1).reshape(-1, 2)


def original_table(mean, cov, ood_cov, M, n):
    """The original's table on the n x n grid for max logit M (the walk restated: argsort, midpoints, running sum)."""
    g = grid_nodes(M, n)
    p_c = multivariate_normal.pdf(g, mean=mean, cov=cov, allow_singular=True)
    p_o = multivariate_normal.pdf(g, mean=np.zeros(2), cov=ood_cov, allow_singular=True)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        r = p_c / p_o
        o = np.argsort(r)
        rs, ps = r[o], p_c[o]
        keep = rs[1:] != rs[:-1]
        x = (0.5 * (rs[1:] + rs[:-1]))[keep]
    y = np.cumsum(ps[1:][keep]) / np.sum(p_c)
    return x, y


def peak_share(mean, cov, M, n):
    """max over grid nodes of p_c / sum of p_c: the largest step of the original's table."""
    g = grid_nodes(M, n)
    p = multivariate_normal.pdf(g, mean=mean, cov=cov, allow_singular=True)
    return float(np.max(p) / np.sum(p))


def infer_max_logit(mean, cov, x, y, n):
    """Solve peak_share(M) = the table's largest y step for M (secant on the smooth, increasing function), then
    pick the float32 value (the original's M is np.max of float32 logits) that reproduces the step best."""
    target = float(np.max(np.diff(np.concatenate(([0.0], y)))))
    if target <= 0:
        return None
    # continuous estimate: peak share ~ p(mean) * dl * ds with dl = (2M + 10) / (n - 1), ds = 1 / (n - 1)
    peak = 1.0 / (2 * np.pi * math.sqrt(np.linalg.det(cov)))
    m0 = max(0.5 * (target / peak * (n - 1) ** 2 - 10), 1e-3)
    f = lambda M: peak_share(mean, cov, M, n) - target  # noqa: E731
    a, b = m0, m0 * 1.02 + 1e-3
    fa, fb = f(a), f(b)
    for _ in range(40):
        if fb == fa:
            break
        c = b - fb * (b - a) / (fb - fa)
        if not np.isfinite(c) or c <= -5:
            return None
        a, fa, b, fb = b, fb, c, f(c)
        if abs(b - a) <= 1e-12 * max(1.0, abs(b)):
            break
    best, best_err = None, np.inf
    v = np.float32(b)
    for k in range(-4, 5):
        cand = np.float32(v)
        step = np.float32(np.inf if k > 0 else -np.inf)
        for _ in range(abs(k)):
            cand = np.nextafter(cand, step)
        err = abs(f(float(cand)))
        if err < best_err:
            best, best_err = float(cand), err
    return best


def verify_max_logit(mean, cov, ood_cov, M, n, x, y):
    """Rebuild the class's table at M and compare with the stored one: (ok, description)."""
    xr, yr = original_table(mean, cov, ood_cov, M, n)
    xr, yr, _ = clean_breakpoints(xr, yr, f"the table rebuilt at M = {M}")
    if xr.shape != x.shape:
        return False, f"rebuilt table has {xr.shape[0]} points, the stored {x.shape[0]}"
    ex = float(np.max(np.abs(xr - x) / x))
    ey = float(np.max(np.abs(yr - y)))
    return ex <= 1e-9 and ey <= 1e-9, f"rebuilt table: max rel. x error {ex:.2e}, max y error {ey:.2e}"


def build_lut(interps, tables, means, covs, ood_cov, M, n=LUT_NODES):
    """values[c, i, j] = the original's score at (logit_j, sim_i): SciPy densities, interp1d on the full table;
    where p_ood underflows (r = inf/NaN in the original) r from the log densities and the last finite y beyond the
    table, as pixood's baseline (build_lut in src/backend/scoring.cpp) computes it."""
    la = np.linspace(-M - 5, M + 5, num=n)
    sa = np.linspace(0.0, 1.0, num=n)
    z = np.stack(np.meshgrid(la, sa), axis=-1).reshape(-1, 2)
    out = np.zeros((len(tables), n, n), np.float32)
    for c, (x, y) in enumerate(tables):
        pc = multivariate_normal.pdf(z, mean=means[c], cov=covs[c])
        po = multivariate_normal.pdf(z, mean=np.zeros(2), cov=ood_cov)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            r = pc / po
            bad = ~(po > 0)
            if np.any(bad):
                r[bad] = np.exp(multivariate_normal.logpdf(z[bad], mean=means[c], cov=covs[c])
                                - multivariate_normal.logpdf(z[bad], mean=np.zeros(2), cov=ood_cov))
        try:
            v = np.asarray(interps[c](r), np.float64)
        except (AttributeError, TypeError, ValueError):  # an interp1d pickled by another SciPy: its own data
            v = np.interp(r, np.concatenate(([0.0], x, [np.inf])), np.concatenate(([0.0], y, [1.0])))
        v = np.where(r >= x[-1], y[-1], v)  # flat beyond the last breakpoint, also at r = +inf
        out[c] = v.reshape(n, n).astype(np.float32)
    return out


# ----------------------------------------------------------------------------------------------------------------
def parse_classes(text, names, default):
    if text is None:
        return default
    if text == "all":
        return list(range(len(names)))
    try:
        ids = [int(t) for t in text.split(",") if t.strip()]
    except ValueError:
        fail(f"--eval-classes '{text}': expected 'all' or a comma-separated list of class indices")
    for i in ids:
        if not 0 <= i < len(names):
            fail(f"--eval-classes: class {i} is out of range 0..{len(names) - 1}")
    return ids


def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _st_dtype(dtype):
    """The safetensors name of a torch dtype (a function: torch is imported only after the arguments are parsed)."""
    return {torch.float64: "F64", torch.float32: "F32", torch.float16: "F16", torch.bfloat16: "BF16",
            torch.int64: "I64", torch.int32: "I32", torch.int16: "I16", torch.int8: "I8", torch.uint8: "U8",
            torch.bool: "BOOL"}[dtype]


def integrity_metadata(settings, tensors):
    """docs/model-format.md "Integrity": SHA-256 of the settings string and of each tensor's
    name NUL dtype NUL shape NUL bytes, as src/model/model_integrity.cpp computes them."""
    per = {}
    for name in sorted(tensors, key=lambda k: k.encode()):
        t = tensors[name].contiguous()
        raw = (t.view(torch.int16) if t.dtype == torch.bfloat16 else t).numpy().tobytes()
        shape = "[" + ", ".join(str(d) for d in t.shape) + "]"
        h = hashlib.sha256(f"{name}\0{_st_dtype(t.dtype)}\0{shape}\0".encode())
        h.update(raw)
        per[name] = h.hexdigest()
    return json.dumps({"algorithm": "sha256", "settings": hashlib.sha256(settings.encode()).hexdigest(),
                       "tensors": per})


def main():
    ap = argparse.ArgumentParser(
        description="Convert an original PixOOD experiment (vojirt/PixOOD) into a pixood .pixood model file.",
        epilog="TRUST: checkpoint-latest.pth is a pickle of Python objects and is unpickled with "
               "Python's pickle module; unpickling can run arbitrary code. Convert only experiments you "
               "made yourself or otherwise trust. See docs/convert.md.")
    ap.add_argument("--experiment", required=True, metavar="DIR",
                    help="the experiment folder: parameters.yaml and checkpoints/checkpoint-latest.pth")
    ap.add_argument("--backbone", required=True, metavar="FILE",
                    help="the DINOv2 weights the experiment ran on (torch-hub .pth, or safetensors in either layout)")
    ap.add_argument("--out", required=True, metavar="M.pixood", help="the model file to write")
    ap.add_argument("--embed-backbone", action="store_true",
                    help="store the backbone tensors in the model (under 'backbone.', their own key names) "
                         "instead of referencing FILE by a path relative to the model")
    ap.add_argument("--threshold", type=float, default=0.995,
                    help="default overlay threshold on the anomaly score (the original plot.py's --thr, 0.995)")
    ap.add_argument("--table-max-error", type=float, default=DEFAULT_TABLE_MAX_ERROR,
                    help="bound on |F_compact - F_full| of the compacted calibration tables (0 = full tables)")
    ap.add_argument("--eval-classes", default=None,
                    help="default classes of anomaly = 1 - max: 'all' or indices '0,1' (the original's default [0, 1])")
    ap.add_argument("--eval-scale-factor", type=int, default=1,
                    help="the original's PixOOD(eval_scale_factor=...) (default 1; its evaluations used 7 or 5)")
    ap.add_argument("--class-names", default=None, help="comma-separated class names (default: Cityscapes' for a "
                                                         "19-class cityscapes experiment, else class_<i>)")
    ap.add_argument("--max-logit", type=float, default=None,
                    help="the calibration grid's M (the largest training logit; the original's training log prints "
                         "it second on its 'N-P log: logits min/max/q1/q9' line). Default: inferred from the tables")
    ap.add_argument("--calibration-grid", type=int, default=2000,
                    help="the N-P calibration grid size (estimate_neyman_pearson_task's grid_num_samples, 2000)")
    ap.add_argument("--no-grid-check", action="store_true",
                    help="do not verify M by rebuilding a calibration table from the class Gaussians")
    ap.add_argument("--decoder-checkpoint", default=None, metavar="FILE",
                    help="checkpoint-backbone.pth (default: DIR/checkpoints/, then OUT_DIR/checkpoints/)")
    ap.add_argument("--backbone-config", default=None, metavar="FILE",
                    help="dinov2_vit_l.yaml (default: OUT_DIR/code/config/, then DIR/code/config/)")
    ap.add_argument("--heads", type=int, default=0,
                    help="attention heads of the backbone (default: config.json beside it, else the torch-hub "
                         "architecture of its width)")
    a = ap.parse_args()
    import_dependencies()
    if not (a.table_max_error >= 0 and math.isfinite(a.table_max_error)):
        fail(f"--table-max-error {a.table_max_error} must be >= 0")
    if a.eval_scale_factor < 1:
        fail("--eval-scale-factor must be >= 1")
    if not math.isfinite(a.threshold):
        fail("--threshold must be finite")

    exp = os.path.abspath(a.experiment)
    if not os.path.isdir(exp):
        fail(f"--experiment {a.experiment} is not a folder")
    par_path = os.path.join(exp, "parameters.yaml")
    cfg = read_yaml(par_path, "experiment configuration")
    C = int(cfg_get(cfg, "MODEL", "NUM_CLASSES", par_path))
    emb_size = int(cfg_get(cfg, "MODEL", "EMB_SIZE", par_path))
    patch = int(cfg_get(cfg, "MODEL", "PATCH_SIZE", par_path))
    net = cfg_get(cfg, "MODEL", "NET", par_path)
    if net != "GROODNetKNMSoftMultiClass":
        fail(f"{par_path}: MODEL.NET is '{net}'; only the PixOOD model GROODNetKNMSoftMultiClass (grood.py) converts")
    if cfg_get(cfg, "MODEL", "TAU_NORM", par_path, required=False):
        fail(f"{par_path}: MODEL.TAU_NORM true (distances divided by tau) is not supported by the format")
    if cfg_get(cfg, "MODEL", "MAHALANOBIS_DIST", par_path, required=False):
        fail(f"{par_path}: MODEL.MAHALANOBIS_DIST true is not supported by the format")
    label = cfg_get(cfg, "INPUT", "IMG_SIZE", par_path)
    if isinstance(label, list) or not isinstance(label, int) or label <= 0:
        fail(f"{par_path}: INPUT.IMG_SIZE {label!r}: only a single longest-side label converts")
    if label % patch:
        fail(f"{par_path}: INPUT.IMG_SIZE {label} is not a multiple of MODEL.PATCH_SIZE {patch} (the original "
             "refuses it too)")
    mean = [float(v) for v in cfg_get(cfg, "INPUT", "NORM_MEAN", par_path)]
    std = [float(v) for v in cfg_get(cfg, "INPUT", "NORM_STD", par_path)]
    if len(mean) != 3 or len(std) != 3:
        fail(f"{par_path}: INPUT.NORM_MEAN / NORM_STD must have 3 entries")
    out_dir = resolve_out_dir(exp, cfg)

    # the backbone + decoder configuration (grood.py: OUT_DIR/code/config/dinov2_vit_l.yaml)
    bcfg_path = a.backbone_config or first_existing(
        [os.path.join(out_dir, "code", "config", "dinov2_vit_l.yaml") if out_dir else None,
         os.path.join(exp, "code", "config", "dinov2_vit_l.yaml")])
    if bcfg_path is None:
        fail("the backbone configuration dinov2_vit_l.yaml was found neither in OUT_DIR/code/config/ nor in "
             f"{os.path.join(exp, 'code', 'config')}/ (give it with --backbone-config)")
    bcfg = read_yaml(bcfg_path, "backbone configuration")
    if cfg_get(bcfg, "MODEL", "NET", bcfg_path) != "DINOv2NetMultiScaleBaseline":
        fail(f"{bcfg_path}: MODEL.NET must be DINOv2NetMultiScaleBaseline (dinov2.py)")
    if int(cfg_get(bcfg, "MODEL", "PATCH_SIZE", bcfg_path)) != 14 or patch != 14:
        fail(f"{bcfg_path}: MODEL.PATCH_SIZE must be 14 (the original asserts it for DINOv2)")
    if cfg_get(bcfg, "MODEL", "FEATURE_RESIZE_FACTOR", bcfg_path) != 1:
        fail(f"{bcfg_path}: MODEL.FEATURE_RESIZE_FACTOR must be 1 (other values are not in the format)")
    arch = str(cfg_get(bcfg, "MODEL", "ARCH", bcfg_path))
    taps = block_ids(cfg_get(bcfg, "MODEL", "MULTISCALE", bcfg_path), bcfg_path)
    b_emb = int(cfg_get(bcfg, "MODEL", "EMB_SIZE", bcfg_path))
    if b_emb != emb_size:
        fail(f"MODEL.EMB_SIZE differs: {bcfg_path} says {b_emb}, {par_path} {emb_size}")

    # the backbone
    bsd, binfo = load_backbone(a.backbone)
    D = binfo["width"]
    if D != emb_size:
        fail(f"--backbone {a.backbone} has width {D}, the experiment's MODEL.EMB_SIZE is {emb_size}")
    if binfo["patch"] != patch:
        fail(f"--backbone {a.backbone} has patch size {binfo['patch']}, the experiment {patch}")
    if taps[-1] >= binfo["depth"] or taps[0] < 0:
        fail(f"taps {taps} (MODEL.MULTISCALE of {bcfg_path}) are out of range for the {binfo['depth']}-block "
             f"backbone {a.backbone}")
    if arch in HUB_ARCHS:
        w, d, _, reg = HUB_ARCHS[arch]
        if (w, d, reg) != (D, binfo["depth"], binfo["registers"]):
            fail(f"--backbone {a.backbone} (width {D}, {binfo['depth']} blocks, {binfo['registers']} registers) is "
                 f"not the experiment's MODEL.ARCH {arch} (width {w}, {d} blocks, {reg} registers)")
    else:
        note(f"MODEL.ARCH '{arch}' is not a torch-hub DINOv2 name; the sizes come from {a.backbone}")
    heads, heads_from = backbone_heads(a, arch, binfo)
    if heads == 0:
        note("the number of attention heads is unknown (give --heads); pixood will derive it at load time")

    # the checkpoints
    latest_path = os.path.join(exp, "checkpoints", "checkpoint-latest.pth")
    latest = load_pickled_checkpoint(latest_path, "checkpoint")
    where = "checkpoint-latest.pth"
    custom = expect_key(latest, "custom_data", where)
    latest_sd = clean_state_dict(latest.get("state_dict", {}), where)
    in_dim = len(taps) * D
    if any(k.startswith("model.decoder.") for k in latest_sd):
        # GROOD's strict load_state_dict of checkpoint-latest would override the backbone checkpoint's decoder
        dec_where, layers = where, decoder_layers(latest_sd, "model.decoder.", where, in_dim, C)
        dec_path = latest_path
    else:
        dec_path = a.decoder_checkpoint or first_existing(
            [os.path.join(exp, "checkpoints", "checkpoint-backbone.pth"),
             os.path.join(out_dir, "checkpoints", "checkpoint-backbone.pth") if out_dir else None])
        if dec_path is None:
            fail(f"checkpoint-backbone.pth (the decoder) was found neither in {os.path.join(exp, 'checkpoints')}/ nor "
                 "in OUT_DIR/checkpoints/ (give it with --decoder-checkpoint)")
        dec = load_pickled_checkpoint(dec_path, "decoder checkpoint")
        dec_where = os.path.basename(dec_path)
        layers = decoder_layers(clean_state_dict(expect_key(dec, "state_dict", dec_where), dec_where), "decoder.",
                                dec_where, in_dim, C)
    protos = prototypes_of(custom, C, emb_size, where)
    proto_check = check_against_kmeans(custom, protos)
    fields, means, covs, ood_cov = np_model_of(custom, C, where)

    names = (a.class_names.split(",") if a.class_names else
             CITYSCAPES if C == 19 and str(cfg_get(cfg, "DATASET", "TRAIN", par_path, required=False)) == "cityscapes"
             else [f"class_{c}" for c in range(C)])
    if len(names) != C:
        fail(f"--class-names gives {len(names)} names for {C} classes")
    eval_classes = parse_classes(a.eval_classes, names, [c for c in (0, 1) if c < C])

    # calibration tables
    tables, stats = [], []
    for c in range(C):
        x, y, st = table_of(fields["interp_fnc"][c], f"{where}: n_p_model.interp_fnc[{c}]")
        tables.append((x, y))
        stats.append(st)

    # M: given or inferred, and checked by rebuilding a table from the class Gaussians
    n_grid = a.calibration_grid
    if a.max_logit is not None:
        M, M_from = float(a.max_logit), "--max-logit"
    else:
        M, M_from = None, "inferred from the tables"
    grid_check = "not checked (--no-grid-check)"
    if a.max_logit is None or not a.no_grid_check:
        ok = False
        for c in range(C):
            x, y = tables[c]
            cand = M if M is not None else infer_max_logit(means[c], covs[c], x, y, n_grid)
            if cand is None:
                continue
            if a.no_grid_check:
                M, ok, grid_check = cand, True, "not checked (--no-grid-check)"
                break
            good, desc = verify_max_logit(means[c], covs[c], ood_cov, cand, n_grid, x, y)
            if good:
                M, ok, grid_check = cand, True, f"class {c}'s table rebuilt on the {n_grid}^2 grid: {desc}"
                if M_from != "--max-logit":
                    M_from = f"inferred from class {c}'s table"
                break
            if a.max_logit is not None:
                fail(f"--max-logit {M} does not reproduce class {c}'s calibration table ({desc}); check the value "
                     "or --calibration-grid, or pass --no-grid-check")
        if not ok:
            fail("could not infer the calibration grid's M (the largest training logit) from the tables; pass "
                 "--max-logit (the training log prints it as the 2nd number of 'N-P log: logits min/max/q1/q9') "
                 "and, if the grid was not 2000 x 2000, --calibration-grid")
    print(f"M (max logit) = {M!r} ({M_from}; {grid_check})")

    # compaction (verified against the contract)
    compact, devs = [], []
    for c, (x, y) in enumerate(tables):
        if a.table_max_error > 0:
            xc, yc = compact_table(x, y, a.table_max_error)
        else:
            xc, yc = x, y
        dev = table_deviation(x, y, xc, yc)
        if dev > a.table_max_error:
            fail(f"internal: class {c}'s compact table deviates by {dev:.3e} > {a.table_max_error:g}")
        compact.append((xc, yc))
        devs.append(dev)
        print(f"class {c} ({names[c]}): {x.shape[0]} -> {xc.shape[0]} table points, max deviation {dev:.2e}")

    lut = build_lut(fields["interp_fnc"], tables, means, covs, ood_cov, M)

    # the file
    out = os.path.abspath(a.out)
    tensors = {}
    for i, (w, b, _) in enumerate(layers):
        tensors[f"decoder.{i}.weight"] = w
        tensors[f"decoder.{i}.bias"] = b
    for c, p in enumerate(protos):
        tensors[f"prototypes.{c}"] = p
    tensors["np.class_mean"] = torch.from_numpy(means.copy())
    tensors["np.class_cov"] = torch.from_numpy(covs.copy())
    tensors["np.ood_mean"] = torch.zeros(2, dtype=torch.float64)
    tensors["np.ood_cov"] = torch.from_numpy(ood_cov.copy())
    for c, (xc, yc) in enumerate(compact):
        tensors[f"np.table_x.{c}"] = torch.from_numpy(np.ascontiguousarray(xc))
        tensors[f"np.table_y.{c}"] = torch.from_numpy(np.ascontiguousarray(yc))
    tensors["np.lut"] = torch.from_numpy(lut)
    backbone = {"arch": arch if arch in HUB_ARCHS else f"custom ({arch}: D={D}, depth {binfo['depth']})",
                "taps": taps, "heads": heads,
                # the original runs torch.hub's DINOv2 whatever layout FILE has: its position-embedding resampling
                # (interpolate_offset 0.1, no antialias; the _reg entry points: offset 0, antialias)
                "pos_interp": "size_antialias" if binfo["registers"] else "scale_offset"}
    if a.embed_backbone:
        backbone["source"] = "embedded"
        for k, t in bsd.items():
            if not t.is_floating_point():
                fail(f"--backbone {a.backbone}: tensor '{k}' is {t.dtype}; embedded tensors must be floating point")
            tensors["backbone." + k] = t.clone().contiguous()
    else:
        backbone["source"] = "file"
        backbone["path"] = os.path.relpath(os.path.abspath(a.backbone), os.path.dirname(out)).replace(os.sep, "/")
        backbone["file_size"] = os.path.getsize(a.backbone)  # checked with the digest on every open
        backbone["sha256"] = sha256(a.backbone)
    meta = {
        "schema_version": SCHEMA_VERSION,
        "backbone": backbone,
        "preprocess": {"label": label, "rounding": "original", "mean": mean, "std": std},
        "classes": names,
        "eval_classes": eval_classes,
        "decoder": [{"activation": act, "bias": True} for (_, _, act) in layers],
        "prototypes": {"counts": [int(p.shape[0]) for p in protos]},
        "similarity": {"slope": 0.5},
        "eval_scale_factor": a.eval_scale_factor,
        "neyman_pearson": {"table_max_error": a.table_max_error, "table_form": "breakpoints"},
        "lut": {"logit_min": -M - 5, "logit_max": M + 5, "sim_min": 0.0, "sim_max": 1.0, "n_logit": LUT_NODES,
                "n_sim": LUT_NODES, "align_corners": True, "padding": "border"},
        "threshold": a.threshold,
        "provenance": {
            "made_by": "scripts/convert_pixood_checkpoint.py",
            "source": "an original PixOOD experiment (github.com/vojirt/PixOOD)",
            "experiment": cfg_get(cfg, "EXPERIMENT", "NAME", par_path, required=False),
            "epoch": latest.get("epoch"),
            "files": {"parameters": "parameters.yaml", "backbone_config": os.path.basename(bcfg_path),
                      "checkpoint": "checkpoints/checkpoint-latest.pth", "decoder": os.path.basename(dec_path),
                      "backbone": os.path.basename(a.backbone)},
            "backbone_sha256": sha256(a.backbone),
            "backbone_heads_from": heads_from,
            "max_logit": M,
            "max_logit_source": M_from,
            "max_logit_check": grid_check,
            "calibration_grid": n_grid,
            "table_points_full": [s["points"] for s in stats],
            "table_points": [int(xc.shape[0]) for xc, _ in compact],
            "table_max_deviation": devs,
            "table_cleaning": stats,
            "prototypes_check": proto_check,
            "lut": "baseline scores at the nodes from the full tables (SciPy densities, interp1d)",
            "versions": {"torch": torch.__version__.split("+")[0], "numpy": np.__version__,
                         "scipy": scipy.__version__},
        },
    }
    os.makedirs(os.path.dirname(out) or ".", exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".convert-", suffix=".pixood", dir=os.path.dirname(out) or ".")
    os.close(fd)
    try:
        settings = json.dumps(meta)
        save_safetensors(tensors, tmp, metadata={"format": "pixood", "pixood": settings,
                                                 "pixood_integrity": integrity_metadata(settings, tensors)})
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp's 0600 -> what a plain open() would give
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
    print(f"wrote {a.out} ({os.path.getsize(out) / 1e6:.2f} MB): {C} classes, taps {taps}, label {label}, "
          f"prototypes {meta['prototypes']['counts']}, backbone {backbone['source']}"
          + ("" if a.embed_backbone else f" ({backbone['path']})"))


if __name__ == "__main__":
    main()
