#!/usr/bin/env python3
"""Throws bad inputs at pixood as a hostile tester would and reports every outcome that is not a clear refusal.

Kinds (issue 24): tampered models (settings out of range or of the wrong type, nested deep, digests recomputed;
tensors of hostile values, ranks and shapes; a removed backbone digest), tampered backbones (safetensors), images
that declare hostile sizes, numbers on every command line and in every PIXOOD_* variable, and the Python module's
arguments. Each case runs with a timeout; a case FAILS when pixood crashes (a signal), hangs (the timeout), prints
a raw C++ message (std::, vector::, basic_string, what():, terminate, out of memory), exits 0 where it must refuse,
or exits 0 with a non-finite map.

    .venv/bin/python scripts/hostile_probe.py [--pixood build/pixood] [--python-module build/python]
        [--write-seeds [--seeds-only]]  # store issue 24's crash inputs as small seeds under tests/fuzz/corpus/

Needs only NumPy (the project venv). Exit 1 when any case fails; the table of failures goes to stdout.
"""
import argparse
import hashlib
import json
import os
import struct
import subprocess
import sys
import tempfile
import zlib

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RAW = ("std::", "vector::", "basic_string", "what():", "terminate called", "out of memory", "bad_alloc",
       "Segmentation", "Floating point", "libgomp")

DT = {"F64": np.float64, "F32": np.float32, "F16": np.float16, "I64": np.int64, "I32": np.int32, "U8": np.uint8,
      "I8": np.int8, "I16": np.int16, "U16": np.uint16, "BOOL": np.bool_}
RANK = {"BOOL": 0, "U8": 1, "I8": 2, "I16": 3, "U16": 4, "F16": 5, "BF16": 6, "I32": 7, "F32": 8, "F64": 9, "I64": 10}


# --- safetensors and pixood digests (docs/model-format.md) ---------------------------------------------------------

def st_read(path):
    b = open(path, "rb").read()
    n = struct.unpack("<Q", b[:8])[0]
    header = json.loads(b[8:8 + n])
    meta = header.pop("__metadata__", {})
    data = b[8 + n:]
    return {k: (v["dtype"], list(v["shape"]), bytes(data[v["data_offsets"][0]:v["data_offsets"][1]]))
            for k, v in header.items()}, meta


def shape_str(s):
    return "[" + ", ".join(str(d) for d in s) + "]"


def st_bytes(tensors, meta, redigest=True):
    meta = dict(meta)
    if redigest and "pixood" in meta:
        def tsha(name, dt, shape, raw):
            return hashlib.sha256(name.encode() + b"\0" + dt.encode() + b"\0" + shape_str(shape).encode() + b"\0" +
                                  raw).hexdigest()
        meta["pixood_integrity"] = json.dumps({"algorithm": "sha256",
                                               "settings": hashlib.sha256(meta["pixood"].encode()).hexdigest(),
                                               "tensors": {k: tsha(k, *v) for k, v in tensors.items()}})
    order = sorted(tensors, key=lambda k: (-RANK[tensors[k][0]], k))
    header, off = ({"__metadata__": meta} if meta else {}), 0
    for k in order:
        dt, shape, raw = tensors[k]
        header[k] = {"dtype": dt, "shape": shape, "data_offsets": [off, off + len(raw)]}
        off += len(raw)
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * ((8 - len(text) % 8) % 8)
    return struct.pack("<Q", len(text)) + text + b"".join(tensors[k][2] for k in order)


def arr(v):
    return np.frombuffer(v[2], dtype=DT[v[0]]).reshape(v[1])


def tensor(a, dt="F32"):
    a = np.array(a, dtype=DT[dt], order="C")
    return (dt, list(a.shape), a.tobytes())


def png(width, height, rgb=None):
    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)
    if rgb is None:
        rgb = np.full((min(height, 4), min(width, 4), 3), 128, np.uint8)
    raw = b"".join(b"\x00" + rgb[y].tobytes() for y in range(rgb.shape[0]))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)) +
            chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


# --- running and judging ------------------------------------------------------------------------------------------

class Probe:
    def __init__(self, pixood, work, timeout):
        self.pixood, self.work, self.timeout = pixood, work, timeout
        self.results = []  # (kind, name, verdict, detail)

    def run(self, kind, name, args, expect="refuse", env=None, npy=None):
        """expect: "refuse" (exit 1 or 2 with a clear message), "ok" (exit 0) or "either"."""
        e = dict(os.environ, **(env or {}))
        try:
            r = subprocess.run([self.pixood, *map(str, args)], capture_output=True, text=True, timeout=self.timeout,
                               env=e)
        except subprocess.TimeoutExpired:
            return self.record(kind, name, "HANG", f"no exit within {self.timeout} s")
        out = (r.stdout + r.stderr).strip()
        last = out.splitlines()[-1] if out else ""
        if r.returncode < 0 or r.returncode >= 128:
            return self.record(kind, name, "CRASH", f"exit {r.returncode}: {last[:160]}")
        raw = [t for t in RAW if t in out]
        if raw:
            return self.record(kind, name, "RAW", f"{raw[0]!r} in: {last[:160]}")
        if r.returncode == 0 and npy is not None:
            for f in npy():
                a = np.load(f)
                if not np.isfinite(a).all():
                    return self.record(kind, name, "NONFINITE", f"{f}: {np.mean(~np.isfinite(a)):.0%} non-finite")
        if expect == "refuse" and r.returncode == 0:
            return self.record(kind, name, "ACCEPTED", last[:160])
        if expect == "ok" and r.returncode != 0:
            return self.record(kind, name, "REFUSED", last[:160])
        if r.returncode not in (0, 1, 2):
            return self.record(kind, name, "EXIT", f"exit {r.returncode}: {last[:160]}")
        if r.returncode != 0 and "error: " not in out:
            return self.record(kind, name, "UNCLEAR", last[:160])
        return self.record(kind, name, "ok", last[:160])

    def record(self, kind, name, verdict, detail):
        self.results.append((kind, name, verdict, detail))
        return verdict


def write(path, data):
    with open(path, "wb") as f:
        f.write(data)
    return path


def seed(target, data):
    """A fuzz seed, named by its SHA-1 as libFuzzer names corpus files."""
    write(os.path.join(ROOT, "tests", "fuzz", "corpus", target, hashlib.sha1(data).hexdigest()), data)


def write_seeds(work, unit_tests):
    """The crash inputs of issue 24 as small fuzz seeds: variants of the tiny model (2 classes, D = 4, a 3x3 LUT)
    with a tiny embedded backbone, command lines, image and safetensors headers."""
    tiny = os.path.join(work, "tiny.pixood")
    subprocess.run([unit_tests, "--gtest_filter=ModelIntegrity.TinyModelRoundTripsWithDigestsAndNoWarning"],
                   check=True, capture_output=True, env=dict(os.environ, PIXOOD_WRITE_FUZZ_SEED=tiny))
    tensors, meta = st_read(tiny)
    settings = json.loads(meta["pixood"])
    rng = np.random.default_rng(24)
    D, H, P, G = 4, 4, 2, 2  # width, MLP, patch, position grid: a DINOv2 block small enough for a seed
    bb = {"cls_token": [1, 1, D], "mask_token": [1, D], "patch_embed.proj.weight": [D, 3, P, P],
          "patch_embed.proj.bias": [D], "pos_embed": [1, 1 + G * G, D], "norm.weight": [D], "norm.bias": [D],
          "blocks.0.norm1.weight": [D], "blocks.0.norm1.bias": [D], "blocks.0.norm2.weight": [D],
          "blocks.0.norm2.bias": [D], "blocks.0.attn.qkv.weight": [3 * D, D], "blocks.0.attn.qkv.bias": [3 * D],
          "blocks.0.attn.proj.weight": [D, D], "blocks.0.attn.proj.bias": [D], "blocks.0.ls1.gamma": [D],
          "blocks.0.ls2.gamma": [D], "blocks.0.mlp.fc1.weight": [H, D], "blocks.0.mlp.fc1.bias": [H],
          "blocks.0.mlp.fc2.weight": [D, H], "blocks.0.mlp.fc2.bias": [D]}
    embedded = dict(tensors)
    for k, shape in bb.items():
        embedded["backbone." + k] = tensor(rng.normal(0, 0.5, shape))
    s = dict(settings)
    s["backbone"] = {"arch": "custom", "heads": 1, "pos_interp": "", "source": "embedded", "taps": [0]}

    def model(t=embedded, edit=None, text=None):
        j = json.loads(json.dumps(s))
        if edit:
            edit(j)
        return st_bytes(t, dict(meta, pixood=text if text is not None else json.dumps(j)))

    def with_tensor(k, value):
        t = dict(embedded)
        t[k] = value
        return t

    seed("fuzz_model", model())
    seed("fuzz_model", model(with_tensor("backbone.patch_embed.proj.weight", tensor(np.zeros([D, 3, 0, 0])))))
    seed("fuzz_model", model(with_tensor("backbone.cls_token", tensor(np.array(1.0)))))
    seed("fuzz_model", model(with_tensor("decoder.0.weight", tensor(np.full([2, 4], 3e38)))))
    deep = json.dumps(s).replace('"provenance": {}', '"provenance": {"d": ' + "[" * 1000 + "]" * 1000 + "}")
    seed("fuzz_model", model(text=deep))
    seed("fuzz_model", model(text=json.dumps(s).replace('"threshold": 0.5', '"threshold": 0.1, "threshold": 0.5')))
    for edit in (lambda j: j.__setitem__("schema_version", 2 ** 40), lambda j: j.__setitem__("schema_version", 1.5),
                 lambda j: j["preprocess"].__setitem__("std", [1e-44] * 3),
                 lambda j: j["preprocess"].__setitem__("mean", [3e38] * 3),
                 lambda j: j["lut"].__setitem__("logit_min", -1e300),
                 lambda j: j.__setitem__("classes", [f"c{i}" for i in range(256)]),
                 lambda j: j["backbone"].__setitem__("heads", 3)):
        seed("fuzz_model", model(edit=edit))
    # A referenced backbone whose size and digest were removed, digests recomputed.
    ref = json.loads(meta["pixood"])
    ref["backbone"].pop("file_size", None)
    ref["backbone"].pop("sha256", None)
    seed("fuzz_model", st_bytes(tensors, dict(meta, pixood=json.dumps(ref))))
    for argv in (["detect", "--model", "m.pixood", "--input", "i.png", "--threads", "100000"],
                 ["detect", "--model", "m.pixood", "--input", "i.png", "--max-frame-mib", "17592186044417"],
                 ["detect", "--model", "m.pixood", "--input", "i.png", "--size", "0x10"],
                 ["random-model", "--depth", "100000", "--out", "r.pixood"],
                 ["random-backbone", "--embed-dim", "16384", "--heads", "128", "--depth", "128", "--out", "b"],
                 ["features", "--backbone", "b", "--image", "i.png", "--size", "1e3", "--out", "f.npy"],
                 ["bench", "--model", "m.pixood", "--sessions", "100000", "--threads", "100000"],
                 ["fit", "--backbone", "b", "--dataset", "folder", "--root", ".", "--out", "m", "--epochs", "1000000000"],
                 ["synth", "--out", "s", "--frames", "99999999999"]):
        seed("fuzz_cli", "\0".join(argv).encode())
    seed("fuzz_image", png(4294967295, 4294967295))
    seed("fuzz_image", png(2 ** 31, 1))
    seed("fuzz_safetensors", png(64, 48))  # another format's magic read as a header length
    seed("fuzz_safetensors", st_bytes({"cls_token": tensor(np.array(1.0)),
                                       "patch_embed.proj.weight": tensor(np.zeros([4, 3, 0, 0]))},
                                      {"pixood_backbone": "[" * 1000 + "]" * 1000}, redigest=False))


# --- the cases ----------------------------------------------------------------------------------------------------

def model_cases(p, base_model, image):
    tensors, meta = st_read(base_model)
    settings = json.loads(meta["pixood"])
    out = os.path.join(p.work, "o")

    def with_settings(edit):
        j = json.loads(meta["pixood"])
        edit(j)
        m = dict(meta, pixood=json.dumps(j))
        return st_bytes(tensors, m)

    def with_tensors(edit):
        t = dict(tensors)
        edit(t)
        return st_bytes(t, meta)

    cases = []
    # Every numeric setting with hostile values of every kind.
    numeric = [("schema_version",), ("preprocess", "label"), ("eval_scale_factor",), ("threshold",),
               ("similarity", "slope"), ("neyman_pearson", "table_max_error"), ("lut", "n_logit"), ("lut", "n_sim"),
               ("lut", "logit_min"), ("lut", "logit_max"), ("lut", "sim_min"), ("lut", "sim_max"),
               ("backbone", "heads")]
    real = {("threshold",), ("similarity", "slope"), ("neyman_pearson", "table_max_error"), ("lut", "logit_min"),
            ("lut", "logit_max"), ("lut", "sim_min"), ("lut", "sim_max")}
    for path in numeric:
        for v in (2 ** 40, 2 ** 64, -1, 1.5, 1e300, -1e300, "7", None, [1], {"a": 1}, True):
            if path in real and v in (-1, 1.5):
                continue  # plausible values of a real setting: the range checks are the unit tests
            def edit(j, path=path, v=v):
                o = j
                for k in path[:-1]:
                    o = o[k]
                o[path[-1]] = v
            name = ".".join(path) + "=" + json.dumps(v)
            cases.append((name, with_settings(edit), "refuse"))
    for key in ("mean", "std"):
        for v in ([1e-44] * 3, [3e38] * 3, [0, 0, 0], [-1, 1, 1], [1, 2], [1, 2, 3, 4], ["a", 1, 1], [1e300, 1, 1]):
            ok = key == "mean" and v in ([0, 0, 0], [-1, 1, 1], [1e-44] * 3)
            cases.append((f"preprocess.{key}={json.dumps(v)}",
                          with_settings(lambda j, k=key, v=v: j["preprocess"].__setitem__(k, v)),
                          "ok" if ok else "refuse"))
    cases.append(("taps=[2^40]", with_settings(lambda j: j["backbone"].__setitem__("taps", [2 ** 40])), "refuse"))
    cases.append(("taps=[1.5]", with_settings(lambda j: j["backbone"].__setitem__("taps", [1.5])), "refuse"))
    cases.append(("taps=[]", with_settings(lambda j: j["backbone"].__setitem__("taps", [])), "refuse"))
    cases.append(("classes x256", with_settings(lambda j: j.__setitem__("classes", [f"c{i}" for i in range(256)])),
                  "refuse"))
    cases.append(("classes=[]", with_settings(lambda j: j.__setitem__("classes", [])), "refuse"))
    cases.append(("eval_classes=[2^40]", with_settings(lambda j: j.__setitem__("eval_classes", [2 ** 40])), "refuse"))
    for depth in (65, 1000, 200000):
        deep = "[" * depth + "]" * depth
        text = meta["pixood"].replace('"provenance":', '"provenance":{"d":' + deep + '},"was":', 1)
        cases.append((f"provenance nested {depth}", st_bytes(tensors, dict(meta, pixood=text)), "refuse"))
    text = meta["pixood"].replace('"threshold":', '"threshold":0.1,"threshold":', 1)
    cases.append(("duplicate key", st_bytes(tensors, dict(meta, pixood=text)), "refuse"))
    # Tensors: values, ranks, shapes.
    dec = [k for k in tensors if k.startswith("decoder.") and k.endswith("weight")][0]
    for v in (3e38, -3e38, 2e6, np.nan, np.inf):
        cases.append((f"{dec}[0]={v}", with_tensors(lambda t, v=v: t.__setitem__(
            dec, tensor(np.concatenate([[v], arr(tensors[dec]).ravel()[1:]]).reshape(tensors[dec][1])))), "refuse"))
    cases.append(("prototypes.0=3e38", with_tensors(lambda t: t.__setitem__(
        "prototypes.0", tensor(np.full(tensors["prototypes.0"][1], 3e38)))), "refuse"))
    for k in [k for k in tensors if k.startswith("backbone.")][:60]:
        dt, shape, _ = tensors[k]
        if dt != "F32":
            continue
        cases.append((f"{k} rank 0", with_tensors(lambda t, k=k: t.__setitem__(k, tensor(np.array(1.0)))), "refuse"))
        cases.append((f"{k} = 3e38", with_tensors(lambda t, k=k, s=shape: t.__setitem__(k, tensor(np.full(s, 3e38)))),
                      "refuse"))
        z = [0] + shape[1:] if shape else [0]
        cases.append((f"{k} shape {z}", with_tensors(lambda t, k=k, z=z: t.__setitem__(k, tensor(np.zeros(z)))),
                      "refuse"))
    cases.append(("patch kernel 0x0", with_tensors(lambda t: t.__setitem__(
        "backbone.patch_embed.proj.weight", tensor(np.zeros([tensors["backbone.patch_embed.proj.weight"][1][0], 3, 0,
                                                             0])))), "refuse"))
    cases.append(("cls_token [0, 1, 2^40]", with_tensors(lambda t: t.__setitem__(
        "backbone.cls_token", ("F32", [0, 1, 2 ** 40], b""))), "refuse"))
    for i, (name, data, expect) in enumerate(cases):
        path = write(os.path.join(p.work, f"model{i}.pixood"), data)
        p.run("model verify", name, ["verify", path], expect)
        o = f"{out}{i}"
        p.run("model detect", name, ["detect", "--model", path, "--input", image, "--output", o], expect,
              npy=lambda o=o: [os.path.join(o, f) for f in os.listdir(o) if f.endswith(".npy")]
              if os.path.isdir(o) else [])


def backbone_cases(p, base_backbone, image):
    tensors, meta = st_read(base_backbone)
    cases = [("no metadata (custom width)", st_bytes(tensors, {}), "refuse"),
             ("metadata heads 2^40", st_bytes(tensors, {"pixood_backbone": json.dumps({"num_attention_heads": 2 ** 40})}),
              "refuse"),
             ("metadata heads 1.5", st_bytes(tensors, {"pixood_backbone": json.dumps({"num_attention_heads": 1.5})}),
              "refuse"),
             ("metadata heads 3 (does not divide)",
              st_bytes(tensors, {"pixood_backbone": json.dumps({"num_attention_heads": 3})}), "refuse"),
             ("metadata nested", st_bytes(tensors, {"pixood_backbone": "[" * 5000 + "]" * 5000}), "refuse"),
             ("metadata not JSON", st_bytes(tensors, {"pixood_backbone": "{"}), "refuse")]
    for k, (dt, shape, _) in list(tensors.items())[:40]:
        t = dict(tensors)
        t[k] = tensor(np.array(2.0))
        cases.append((f"{k} rank 0", st_bytes(t, meta), "refuse"))
        t = dict(tensors)
        t[k] = tensor(np.full(shape, 3e38))
        cases.append((f"{k} = 3e38", st_bytes(t, meta), "refuse" if "periods" not in k else "refuse"))
    for i, (name, data, expect) in enumerate(cases):
        path = write(os.path.join(p.work, f"bb{i}.safetensors"), data)
        p.run("backbone", name, ["features", "--backbone", path, "--image", image, "--size", "28", "--out",
                                 os.path.join(p.work, "f.npy")], expect)
    # config.json beside the checkpoint.
    d = os.path.join(p.work, "withcfg")
    os.makedirs(d, exist_ok=True)
    write(os.path.join(d, "b.safetensors"), st_bytes(tensors, meta))
    for cfg in ('{"num_attention_heads": 2.5}', '{"num_attention_heads": 1099511627776}', '{"layer_norm_eps": -1}',
                '{"layer_norm_eps": "x"}', '{"rope_theta": "x"}', '{"layer_norm_eps": 1e300}', "[" * 3000 + "]" * 3000,
                '{"a": 1, "a": 2}', "{", '{"num_attention_heads": 0}', '{"num_attention_heads": null, "a": [' +
                "[" * 100 + "]" * 100 + "]}"):
        write(os.path.join(d, "config.json"), cfg.encode())
        p.run("config.json", cfg[:40], ["features", "--backbone", os.path.join(d, "b.safetensors"), "--image", image,
                                        "--size", "28", "--out", os.path.join(p.work, "f.npy")], "refuse")
    os.remove(os.path.join(d, "config.json"))
    os.mkdir(os.path.join(d, "config.json"))
    p.run("config.json", "a folder", ["features", "--backbone", os.path.join(d, "b.safetensors"), "--image", image,
                                      "--size", "28", "--out", os.path.join(p.work, "f.npy")], "refuse")


def image_cases(p, model):
    for w, h in ((4294967295, 4294967295), (2 ** 31, 1), (0, 5), (1, 2 ** 31 - 1), (65536, 65536), (100000, 100000)):
        path = write(os.path.join(p.work, f"img_{w}x{h}.png"), png(w, h))
        p.run("image", f"PNG {w}x{h}", ["detect", "--model", model, "--input", path, "--output",
                                        os.path.join(p.work, "oi")], "refuse")
    folder = os.path.join(p.work, "folder.png")
    os.makedirs(folder, exist_ok=True)
    p.run("image", "folder as --image", ["features", "--backbone", model, "--image", folder, "--size", "28", "--out",
                                         os.path.join(p.work, "f.npy")], "refuse")


def option_cases(p, model, backbone, image):
    bad = ["-1", "0x10", "010x", " 4", "+4", "1e3", "1.5", "99999999999", "18446744073709551616", "nan", "inf", "",
           "4k", "100000", "2147483648"]
    out = os.path.join(p.work, "oo")
    commands = {
        "detect": (["detect", "--model", model, "--input", image, "--output", out],
                   ["--size", "--threads", "--every", "--max-frame-mib", "--threshold"]),
        "features": (["features", "--backbone", backbone, "--image", image, "--out", os.path.join(p.work, "f.npy")],
                     ["--size", "--threads", "--repeat", "--heads"]),
        "random-model": (["random-model", "--out", os.path.join(p.work, "r.pixood")],
                         ["--depth", "--embed-dim", "--heads", "--mlp", "--classes", "--prototypes", "--size", "--seed"]),
        "random-backbone": (["random-backbone", "--out", os.path.join(p.work, "r.safetensors")],
                            ["--depth", "--embed-dim", "--heads", "--mlp", "--layer-scale", "--pos-scale", "--seed"]),
        "synth": (["synth", "--out", os.path.join(p.work, "s")],
                  ["--frames", "--val-frames", "--anomaly-frames", "--width", "--height", "--seed"]),
        "bench": (["bench", "--model", model, "--iters", "1", "--warmup", "0"],
                  ["--size", "--iters", "--warmup", "--threads", "--sessions", "--soak", "--soak-window", "--gpu"]),
        "export": (["export", "--model", model, "--input-size", "64x48", "--out", os.path.join(p.work, "ex")],
                   ["--label"]),
        "eval": (["eval", "--dataset", "folder", "--root", p.work, "--model", model, "--out", os.path.join(p.work, "e")],
                 ["--threads", "--worst"]),
    }
    # A value some option takes (a float in range, a large seed) may succeed; what must never happen is a crash, a
    # hang, a raw message or a silent reinterpretation (hex, octal, spaces, wrap): those values must be refused.
    must_refuse = {"0x10", "010x", " 4", "+4", "99999999999", "18446744073709551616", "nan", "inf", "", "4k"}
    long_work = {"--iters", "--warmup", "--soak", "--soak-window", "--repeat", "--seed"}  # in range: just slow
    for cmd, (base, options) in commands.items():
        for opt in options:
            for v in bad:
                if opt in long_work and v in ("100000", "2147483648", "99999999999", "1e3", "1.5"):
                    continue
                args = base + [opt, v] + (["--size", "28"] if cmd == "features" and opt != "--size" else [])
                expect = "refuse" if v in must_refuse and not (opt == "--seed" and v == "99999999999") else "either"
                p.run("option", f"{cmd} {opt} {v!r}", args, expect)
    for var in ("PIXOOD_MAX_IMAGE_PIXELS", "PIXOOD_MAX_TENSOR_BYTES", "PIXOOD_MAX_HEADER_BYTES", "PIXOOD_MAX_RANK",
                "PIXOOD_MAX_JSON_DEPTH"):
        for v in ("0", "-1", "lots", "0x10", "18446744073709551616", " 5", "1e9"):
            p.run("environment", f"{var}={v!r}", ["verify", model], "refuse", env={var: v})


def python_cases(p, model, image_png):
    code = r'''
import os, sys, json, numpy as np
import pixood
results = []
def case(name, f, expect="refuse"):
    try:
        f()
        results.append((name, "ok" if expect != "refuse" else "ACCEPTED", ""))
    except (pixood.Error, TypeError, ValueError) as e:
        msg = str(e)
        raw = [t for t in ("std::", "vector::", "basic_string", "what():", "out of memory") if t in msg]
        if raw: results.append((name, "RAW", msg[:160]))
        elif expect == "ok": results.append((name, "REFUSED", msg[:160]))
        else: results.append((name, "ok", msg[:160]))
    except MemoryError as e:
        results.append((name, "RAW", "MemoryError"))
m = pixood.Model(sys.argv[1])
s = m.session(threads=1)
img = np.full((48, 64, 3), 100, np.uint8)
for t in (100000, -1, 2**31, 2**40, 1.5, "2", None):
    case(f"session(threads={t!r})", lambda t=t: m.session(threads=t))
for l in (-1, 2**31, 2**40, 10**6):
    case(f"session(label={l!r})", lambda l=l: m.session(label=l))
case("float 0-255", lambda: s.detect(img.astype(np.float32)))
case("float NaN", lambda: s.detect(np.full((48, 64, 3), np.nan, np.float32)))
case("float -0.1", lambda: s.detect(np.full((48, 64, 3), -0.1, np.float32)))
case("float 1.0001", lambda: s.detect(np.full((48, 64, 3), 1.0001, np.float32)))
case("float in range", lambda: s.detect(img.astype(np.float32) / 255), "ok")
ro = np.frombuffer(img.tobytes(), np.uint8).reshape(img.shape)
case("read-only uint8", lambda: s.detect(ro), "ok")
case("0x0 image", lambda: s.detect(np.zeros((0, 0, 3), np.uint8)))
case("1x1 image", lambda: s.detect(np.zeros((1, 1, 3), np.uint8)), "ok")
case("int64 image", lambda: s.detect(img.astype(np.int64)))
case("4 channels", lambda: s.detect(np.zeros((4, 4, 4), np.uint8)))
case("2-D image", lambda: s.detect(np.zeros((4, 4), np.uint8)))
case("chw uint8", lambda: s.detect(img, layout="chw"))
case("layout x", lambda: s.detect(img, layout="x"))
d = os.path.join(sys.argv[2], "pydir.png"); os.makedirs(d, exist_ok=True)
case("load_rgb(folder)", lambda: pixood.load_rgb(d))
f = os.path.join(sys.argv[2], "pyfifo.png")
if not os.path.exists(f): os.mkfifo(f)
case("load_rgb(fifo)", lambda: pixood.load_rgb(f))
case("load_rgb(/dev/zero)", lambda: pixood.load_rgb("/dev/zero"))
case("load_rgb(missing)", lambda: pixood.load_rgb(os.path.join(sys.argv[2], "none.png")))
case("Model(folder)", lambda: pixood.Model(d))
case("Model(fifo)", lambda: pixood.Model(f))
case("Model(png)", lambda: pixood.Model(sys.argv[3]))
case("set_default_threads(10**6)", lambda: pixood.set_default_threads(10**6))
case("Backbone.load(png)", lambda: pixood.Backbone.load(sys.argv[3]))
print(json.dumps(results))
'''
    env = dict(os.environ)
    try:
        r = subprocess.run([sys.executable, "-c", code, model, p.work, image_png], capture_output=True, text=True,
                           timeout=120, env=env)
    except subprocess.TimeoutExpired:
        p.record("python", "module cases", "HANG", "no exit within 120 s")
        return
    if r.returncode != 0:
        p.record("python", "module cases", "CRASH", (r.stderr or r.stdout).strip().splitlines()[-1][:160])
        return
    for name, verdict, detail in json.loads(r.stdout.strip().splitlines()[-1]):
        p.record("python", name, verdict, detail)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pixood", default=os.path.join(ROOT, "build", "pixood"))
    ap.add_argument("--python-module", default=os.path.join(ROOT, "build", "python"))
    ap.add_argument("--timeout", type=float, default=60)
    ap.add_argument("--write-seeds", action="store_true")
    ap.add_argument("--seeds-only", action="store_true", help="with --write-seeds: only write the seeds")
    ap.add_argument("--unit-tests", default=os.path.join(ROOT, "build", "tests", "unit_tests"),
                    help="writes the tiny model the model seeds derive from (--write-seeds)")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="pixood-probe-") as work:
        p = Probe(a.pixood, work, a.timeout)
        model, backbone = os.path.join(work, "m.pixood"), os.path.join(work, "bb.safetensors")
        image = write(os.path.join(work, "img.png"), png(64, 48, np.random.default_rng(0).integers(
            0, 255, (48, 64, 3), dtype=np.uint8)))
        for args in (["random-model", "--arch", "dinov3_vits16", "--depth", "2", "--embed-dim", "32", "--heads", "2",
                      "--mlp", "64", "--classes", "3", "--prototypes", "4", "--size", "64", "--out", model],
                     ["random-backbone", "--arch", "dinov2_vits14", "--depth", "1", "--embed-dim", "32", "--heads", "2",
                      "--mlp", "64", "--out", backbone]):
            subprocess.run([a.pixood, *args], check=True, capture_output=True)
        if a.write_seeds:
            write_seeds(work, a.unit_tests)
            if a.seeds_only:
                return 0
        model_cases(p, model, image)
        backbone_cases(p, backbone, image)
        image_cases(p, model)
        option_cases(p, model, backbone, image)
        if os.path.isdir(a.python_module):
            sys.path.insert(0, a.python_module)
            os.environ["PYTHONPATH"] = a.python_module + os.pathsep + os.environ.get("PYTHONPATH", "")
            python_cases(p, model, image)
        bad = [r for r in p.results if r[2] != "ok"]
        kinds = {}
        for kind, _, verdict, _ in p.results:
            kinds.setdefault(kind, [0, 0])
            kinds[kind][0] += 1
            kinds[kind][1] += verdict != "ok"
        print(f"{len(p.results)} cases, {len(bad)} not clearly refused or accepted:")
        for kind, (n, nbad) in kinds.items():
            print(f"  {kind:<14} {n:4d} cases, {nbad} failed")
        for kind, name, verdict, detail in bad:
            print(f"{verdict:<10} {kind:<14} {name}: {detail}")
        return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
