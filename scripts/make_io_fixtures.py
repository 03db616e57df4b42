#!/usr/bin/env python3
# Writes the file-format fixtures under tests/fixtures/io/ (with expected.json) and the fuzz seed corpora.
# PyPI packages: torch, numpy, safetensors.
# Run: python scripts/make_io_fixtures.py  (from the repository root; overwrites the folder's files)
import io
import json
import os
import pickle
import pickletools
import struct
import zipfile
from collections import OrderedDict

import sys
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from script_deps import require  # noqa: E402
require(os.path.basename(__file__), "numpy>=1.22", "safetensors>=0.3", "torch>=1.13")

import numpy as np
import safetensors.torch
import torch

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
OUT = os.path.join(ROOT, "tests", "fixtures", "io")
DTYPE_NAMES = {
    torch.float64: "F64", torch.float32: "F32", torch.float16: "F16", torch.bfloat16: "BF16",
    torch.int64: "I64", torch.int32: "I32", torch.int16: "I16", torch.int8: "I8",
    torch.uint8: "U8", torch.uint16: "U16", torch.bool: "BOOL",
}
expected = {}


def pattern(n, k, dtype):
    # Deterministic small values, exact in every dtype (quarters for floats).
    raw = [(i * 7 + k * 13) % 23 for i in range(n)]
    if dtype == torch.bool:
        return torch.tensor([r % 2 == 1 for r in raw], dtype=torch.bool)
    if dtype in (torch.uint8, torch.uint16):
        return torch.tensor(raw, dtype=torch.int64).to(dtype)
    if dtype.is_floating_point:
        return torch.tensor([(r - 11) / 4 for r in raw], dtype=torch.float64).to(dtype)
    return torch.tensor([r - 11 for r in raw], dtype=dtype)


def describe(t):
    t = t.detach()
    if t.dtype == torch.uint16:
        values = t.to(torch.int64).flatten().tolist()
    elif t.dtype.is_floating_point:
        values = t.to(torch.float64).flatten().tolist()
    else:
        values = t.to(torch.int64).flatten().tolist()
    return {"dtype": DTYPE_NAMES[t.dtype], "shape": list(t.shape), "values": values}


def path(name):
    return os.path.join(OUT, name)


class Tiny(torch.nn.Module):
    def __init__(self):
        super().__init__()
        self.proj = torch.nn.Linear(3, 2)
        self.norm = torch.nn.LayerNorm(2)
        with torch.no_grad():
            self.proj.weight.copy_(pattern(6, 1, torch.float32).reshape(2, 3))
            self.proj.bias.copy_(pattern(2, 2, torch.float32))


def state_dict_fixture():
    sd = Tiny().state_dict()  # an OrderedDict with `_metadata`, which torch.save pickles through BUILD
    shapes = {torch.float64: [2, 3], torch.float32: [4], torch.float16: [3, 2], torch.bfloat16: [2, 2, 2],
              torch.int64: [3], torch.int32: [2, 3], torch.int16: [5], torch.int8: [7], torch.uint8: [2, 5],
              torch.bool: [9]}
    for k, (dtype, shape) in enumerate(shapes.items()):
        n = int(np.prod(shape))
        sd["dtype." + DTYPE_NAMES[dtype].lower()] = pattern(n, k, dtype).reshape(shape)
    sd["dtype.i64"][1] = 2**40 + 1  # needs all 64 bits
    base = pattern(12, 20, torch.float32)
    sd["strided.transposed"] = base.reshape(3, 4).t()  # stride (1, 4)
    sd["strided.columns"] = pattern(20, 21, torch.float32).reshape(4, 5)[:, 1:4]  # offset 1, stride (5, 1)
    shared = pattern(10, 22, torch.float32)
    sd["shared.head"] = shared[:6].reshape(2, 3)
    sd["shared.tail"] = shared[4:]  # same storage at element offset 4
    sd["tied"] = sd["proj.weight"]  # the same tensor object twice: pickled once, then fetched from the memo
    sd["param"] = torch.nn.Parameter(pattern(4, 23, torch.float32))
    sd["scalar"] = torch.tensor(3.25)
    sd["empty"] = torch.zeros(0, 3)
    torch.save(sd, path("state_dict.pth"))
    expected["state_dict.pth"] = {k: describe(v) for k, v in sd.items()}
    return sd


def small_sd():
    return OrderedDict([("w", pattern(6, 30, torch.float32).reshape(2, 3)), ("b", pattern(2, 31, torch.float16))])


def nested_fixtures():
    sd = small_sd()
    torch.save({"model": sd, "epoch": 3, "args": {"lr": 0.5, "name": "tiny", "ids": [1, 2], "device":
                torch.device("cpu")}}, path("nested_model.pth"))
    expected["nested_model.pth"] = {k: describe(v) for k, v in sd.items()}
    torch.save({"teacher": sd, "student": {"x": torch.ones(1)}, "iteration": 5}, path("teacher_proto4.pth"),
               pickle_protocol=4)
    expected["teacher_proto4.pth"] = {k: describe(v) for k, v in sd.items()}
    torch.save({"w": sd["w"], "step": 7}, path("not_tensor.pth"))
    torch.save(sd, path("legacy.pth"), _use_new_zipfile_serialization=False)


def saved_bytes(obj):
    buf = io.BytesIO()
    torch.save(obj, buf)
    return buf.getvalue()


def fixed_time(name, compression):
    """A zip entry dated 1980-01-01, so that regenerating gives the same bytes."""
    info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
    info.compress_type = compression
    return info


def rewrite_zip(name, src_bytes, edits, compression=zipfile.ZIP_STORED):
    """Copies a torch.save zip, replacing entries by suffix (edits: suffix -> bytes, or None to drop)."""
    src = zipfile.ZipFile(io.BytesIO(src_bytes))
    with zipfile.ZipFile(path(name), "w", compression) as dst:
        for info in src.infolist():
            data = src.read(info)
            for suffix, new in edits.items():
                if info.filename.endswith(suffix):
                    data = new
            if data is not None:
                dst.writestr(fixed_time(info.filename, compression), data)
        for suffix, new in edits.items():
            if suffix.startswith("+"):
                dst.writestr(fixed_time("archive/" + suffix[1:], compression), new)


def replace_pickle(name, pickle_bytes):
    """A real torch.save zip with data.pkl swapped for `pickle_bytes` (never unpickled here)."""
    pickletools.dis(pickle_bytes, out=io.StringIO())  # well-formed, so the reader's refusal is what stops it
    rewrite_zip(name, saved_bytes(small_sd()), {"/data.pkl": pickle_bytes})


def broken_zip_fixtures():
    good = saved_bytes(small_sd())  # entries archive/data/0 ("w", 6 floats) and archive/data/1 ("b", 2 halves)
    pkl = zipfile.ZipFile(io.BytesIO(good)).read("archive/data.pkl")
    rewrite_zip("deflated.pth", good, {}, zipfile.ZIP_DEFLATED)
    rewrite_zip("missing_storage.pth", good, {"/data/1": None})
    rewrite_zip("short_storage.pth", good, {"/data/0": b"\0" * 20})
    assert pkl.count(b"QK\x00") == 2
    rewrite_zip("view_out_of_bounds.pth", good, {"/data.pkl": pkl.replace(b"QK\x00", b"QK\x05", 1)})
    rewrite_zip("big_endian.pth", good, {"/byteorder": b"big"})
    rewrite_zip("torchscript.pth", good, {"+constants.pkl": b"\x80\x02).", "+code/__torch__.py": b""})
    # Stride-0 views: a legitimate small expansion, and one patched to claim 2^31 - 1 elements of one float.
    expanded = OrderedDict([("expanded", pattern(3, 40, torch.float32).expand(4, 3))])
    torch.save(expanded, path("expanded.pth"))
    expected["expanded.pth"] = {k: describe(v) for k, v in expanded.items()}
    bomb = saved_bytes(OrderedDict([("huge", torch.zeros(1).expand(5))]))
    bomb_pkl = zipfile.ZipFile(io.BytesIO(bomb)).read("archive/data.pkl")
    assert bomb_pkl.count(b"K\x05\x85") == 1
    rewrite_zip("expansion_bomb.pth", bomb, {"/data.pkl": bomb_pkl.replace(b"K\x05\x85", b"J\xff\xff\xff\x7f\x85")})
    with zipfile.ZipFile(path("plain.zip"), "w") as z:
        z.writestr(fixed_time("hello.txt", zipfile.ZIP_STORED), b"not a checkpoint")
    # A flipped data byte with the CRC left as it was.
    src = bytearray(good)
    info = zipfile.ZipFile(io.BytesIO(good)).getinfo("archive/data/0")
    name_len, extra_len = struct.unpack("<HH", src[info.header_offset + 26:info.header_offset + 30])
    src[info.header_offset + 30 + name_len + extra_len] ^= 0xFF
    with open(path("bad_crc.pth"), "wb") as f:
        f.write(bytes(src))


class EvalPayload:
    def __reduce__(self):
        return (eval, ("__import__('os').system('echo pwned')",))


def malicious_fixtures():
    # Protocol 2, as torch.save writes: os.system('echo pwned') via GLOBAL + REDUCE.
    cmd = b"echo pwned"
    os_system = b"\x80\x02cos\nsystem\nq\x00X" + struct.pack("<I", len(cmd)) + cmd + b"q\x01\x85q\x02Rq\x03."
    replace_pickle("evil_os_system.pth", os_system)
    # Protocol 4: builtins.eval through STACK_GLOBAL.
    replace_pickle("evil_eval.pth", pickle.dumps(EvalPayload(), protocol=4))
    # INST (protocol 0 class instantiation) calling os.system; refused for its opcode.
    inst = b"\x80\x02(X" + struct.pack("<I", len(cmd)) + cmd + b"ios\nsystem\n."
    replace_pickle("evil_opcode.pth", inst)


def safetensors_fixture():
    dtypes = [("t_f64", torch.float64, [2, 3]), ("t_f32", torch.float32, [4]), ("t_f16", torch.float16, [3, 2]),
              ("t_bf16", torch.bfloat16, [2, 2, 2]), ("t_i64", torch.int64, [3]), ("t_i32", torch.int32, [2, 3]),
              ("t_i16", torch.int16, [5]), ("t_i8", torch.int8, [7]), ("t_u8", torch.uint8, [2, 5]),
              ("t_u16", torch.uint16, [3]), ("t_bool", torch.bool, [9]), ("z_empty", torch.float32, [0, 4]),
              ("z_scalar", torch.float32, [])]
    tensors = {}
    for k, (name, dtype, shape) in enumerate(dtypes):
        n = int(np.prod(shape)) if shape else 1
        tensors[name] = pattern(n, k, dtype).reshape(shape)
    # One metadata key: the official writer orders several keys randomly (a Rust HashMap).
    safetensors.torch.save_file(tensors, path("python_written.safetensors"), metadata={"format": "pt"})
    expected["python_written.safetensors"] = {"metadata": {"format": "pt"},
                                              "tensors": {k: describe(v) for k, v in tensors.items()}}


def npy_fixtures():
    specs = [("f8", np.float64, (2, 3)), ("f4", np.float32, (4,)), ("f2", np.float16, (3, 2)),
             ("i8", np.int64, (3,)), ("i4", np.int32, (2, 3)), ("i2", np.int16, (5,)), ("i1", np.int8, (7,)),
             ("u1", np.uint8, (2, 5)), ("u2", np.uint16, (3,)), ("b1", np.bool_, (9,)),
             ("scalar", np.float32, ()), ("empty", np.float32, (0, 3)), ("rank4", np.int16, (2, 1, 3, 2))]
    for k, (name, dtype, shape) in enumerate(specs):
        n = int(np.prod(shape)) if shape else 1
        raw = np.array([(i * 7 + k * 13) % 23 for i in range(n)], dtype=np.int64)
        if dtype == np.bool_:
            a = (raw % 2 == 1)
        elif np.issubdtype(dtype, np.floating):
            a = ((raw - 11) / 4).astype(dtype)
        elif np.issubdtype(dtype, np.unsignedinteger):
            a = raw.astype(dtype)
        else:
            a = (raw - 11).astype(dtype)
        a = a.reshape(shape)
        np.save(path(f"{name}.npy"), a)
        expected[f"{name}.npy"] = describe(torch.from_numpy(a.copy(order="C")))
    a = (np.arange(6, dtype=np.float32) / 2).reshape(2, 3)
    for version in [(2, 0), (3, 0)]:
        with open(path(f"v{version[0]}.npy"), "wb") as f:
            np.lib.format.write_array(f, a, version=version)
        expected[f"v{version[0]}.npy"] = describe(torch.from_numpy(a))
    np.save(path("fortran.npy"), np.asfortranarray(a))
    np.save(path("big_endian.npy"), a.astype(">f4"))
    np.save(path("object.npy"), np.array([1, "x"], dtype=object), allow_pickle=True)


def write_corpora():
    """Seed corpora for tests/fuzz: a few fixtures, the bare pickles inside them, and broken variants."""
    corpus = os.path.join(ROOT, "tests", "fuzz", "corpus")

    def put(target, name, data):
        os.makedirs(os.path.join(corpus, target), exist_ok=True)
        with open(os.path.join(corpus, target, name), "wb") as f:
            f.write(data)

    def fixture_bytes(name):
        with open(path(name), "rb") as f:
            return f.read()

    st = fixture_bytes("python_written.safetensors")
    put("fuzz_safetensors", "python_written", st)
    put("fuzz_safetensors", "truncated", st[:-7])
    for name, header, data in [
            ("empty", b"{}      ", b""),
            ("one", b'{"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]}}', b"\0" * 8),
            ("overlap", b'{"a":{"dtype":"U8","shape":[2],"data_offsets":[0,2]},'
                        b'"b":{"dtype":"U8","shape":[2],"data_offsets":[1,3]}}', b"\0" * 3),
            ("metadata", b'{"__metadata__":{"k":"v","n":1},"x":{"dtype":"BOOL","shape":[],"data_offsets":[0,1]}}',
             b"\1")]:
        put("fuzz_safetensors", name, struct.pack("<Q", len(header)) + header + data)
    for name in ["deflated.pth", "nested_model.pth", "teacher_proto4.pth", "evil_eval.pth", "state_dict.pth"]:
        data = fixture_bytes(name)
        put("fuzz_pth", name, data)
        z = zipfile.ZipFile(io.BytesIO(data))
        put("fuzz_pth", name + ".pkl", z.read([n for n in z.namelist() if n.endswith("/data.pkl")][0]))
    put("fuzz_pth", "legacy.pth", fixture_bytes("legacy.pth"))
    for name in ["f4", "u2", "scalar", "rank4", "v2", "v3", "fortran", "big_endian"]:
        put("fuzz_npy", name, fixture_bytes(name + ".npy"))
    put("fuzz_npy", "truncated", fixture_bytes("f8.npy")[:-3])


def main():
    os.makedirs(OUT, exist_ok=True)
    torch.manual_seed(0)
    state_dict_fixture()
    nested_fixtures()
    malicious_fixtures()
    broken_zip_fixtures()
    expected["small_sd"] = {k: describe(v) for k, v in small_sd().items()}
    safetensors_fixture()
    npy_fixtures()
    with open(path("expected.json"), "w") as f:
        json.dump(expected, f, indent=1, sort_keys=True)
        f.write("\n")
    write_corpora()


if __name__ == "__main__":
    main()
