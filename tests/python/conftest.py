"""Fixtures of the Python tests: the pixood CLI, small fitted models on random backbones, exports with their
reference outputs. Everything is built once per test session under one temporary folder."""
import hashlib
import json
import os
import struct
import subprocess
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
# pixood/onnx_runtime.py imports only NumPy and ONNX Runtime: it is put on the path as a module of its own, as a
# deploy target without pixood uses it (docs/deploy.md).
sys.path.insert(0, os.path.join(ROOT, "python", "pixood"))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from pngio import scene, write_png  # noqa: E402

PIXOOD = os.environ.get("PIXOOD_CLI", os.path.join(ROOT, "build", "pixood"))

# Random backbones (pixood random-backbone), each fitted on two small synthetic frames so that the N-P scores
# are not saturated: demo = the demo's backbone shape (DINOv2-style D=192, 4 blocks, patch 14).
BACKBONES = {
    "demo": ["--arch", "dinov2_vits14", "--embed-dim", "192", "--heads", "3", "--depth", "4", "--mlp", "768",
             "--layer-scale", "0.1", "--pos-scale", "0.1"],
    "vits14": ["--arch", "dinov2_vits14", "--layer-scale", "0.1"],
    "dinov3s16": ["--arch", "dinov3_vits16", "--layer-scale", "0.1"],
    # Hugging Face layout with registers: position grid by bicubic to size with antialias.
    "reg_hf": ["--arch", "dinov2_vits14_reg", "--depth", "2", "--layout", "hf", "--layer-scale", "0.1"],
}


# The models' resolution label: small networks (112 x 56 for a 2:1 frame), because the references run pixood's CPU
# backend, and the graphs' correctness does not depend on the size beyond the shapes the cases vary.
FIT_LABEL = 112


def pixood(*args, check=True):
    r = subprocess.run([PIXOOD, *map(str, args)], capture_output=True, text=True)
    if check and r.returncode != 0:
        raise AssertionError(f"pixood {' '.join(map(str, args))} failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")
    return r


@pytest.fixture(scope="session")
def work(tmp_path_factory):
    return tmp_path_factory.mktemp("export")


@pytest.fixture(scope="session")
def dataset(work):
    root = work / "dataset"
    (root / "images").mkdir(parents=True)
    (root / "labels").mkdir()
    for i in range(2):
        img, lab = scene(448, 224, i)
        write_png(root / "images" / f"f{i}.png", img)
        write_png(root / "labels" / f"f{i}.png", lab)
    (root / "classes.json").write_text(json.dumps({"classes": ["road", "building", "sky"]}))
    return root


class Models:
    def __init__(self, work, dataset):
        self.work, self.dataset, self.cache = work, dataset, {}

    def get(self, name):
        if name not in self.cache:
            base = name.split("+")[0]
            bb = self.work / f"{base}.safetensors"
            if not bb.exists():
                pixood("random-backbone", *BACKBONES[base], "--seed", "1", "--out", bb)
            model = self.work / f"{name}.pixood"
            if name == base:
                pixood("fit", "--backbone", bb, "--dataset", "folder", "--root", self.dataset, "--classes-file",
                       self.dataset / "classes.json", "--size", str(FIT_LABEL), "--epochs", "2", "--lr", "1e-3",
                       "--prototypes", "8", "--knn-epochs", "2", "--np-grid", "200", "--seed", "1",
                       "--threads", "2", "--cache", self.work / f"{base}.cache", "--out", model)
            else:  # "+f2": the same model with eval_scale_factor 2
                set_model_config(self.get(base), model, {"eval_scale_factor": 2})
            self.cache[name] = model
        return self.cache[name]


def set_model_config(src, dst, changes):
    """Copies a .pixood (safetensors) file with keys of its JSON configuration changed."""
    data = open(src, "rb").read()
    n = struct.unpack("<Q", data[:8])[0]
    header = json.loads(data[8:8 + n])
    cfg = json.loads(header["__metadata__"]["pixood"])
    cfg.update(changes)
    header["__metadata__"]["pixood"] = json.dumps(cfg)
    # An intended edit: the settings digest (docs/model-format.md "Integrity") is recomputed with it.
    integrity = header["__metadata__"].get("pixood_integrity")
    if integrity is not None:
        record = json.loads(integrity)
        record["settings"] = hashlib.sha256(header["__metadata__"]["pixood"].encode()).hexdigest()
        header["__metadata__"]["pixood_integrity"] = json.dumps(record)
    h = json.dumps(header).encode()
    h += b" " * (-len(h) % 8)
    open(dst, "wb").write(struct.pack("<Q", len(h)) + h + data[8 + n:])


@pytest.fixture(scope="session")
def models(work, dataset):
    return Models(work, dataset)


class Exports:
    """`pixood export ... --reference-image` once per (model, size, options)."""

    def __init__(self, work, models):
        self.work, self.models, self.cache = work, models, {}

    def get(self, model, width, height, *options, reference=True):
        key = (model, width, height, options, reference)
        if key not in self.cache:
            out = self.work / ("x_" + "_".join([model, f"{width}x{height}", *[o.strip("-") for o in options]]))
            image = self.work / f"frame_{width}x{height}.png"
            if not image.exists():
                write_png(image, scene(width, height, 1000 + width + height)[0])
            ref = ["--reference-image", image] if reference else []
            pixood("export", "--model", self.models.get(model), "--input-size", f"{width}x{height}", *ref, *options,
                   "--out", out)
            self.cache[key] = out
        return self.cache[key]


@pytest.fixture(scope="session")
def exports(work, models):
    return Exports(work, models)


def load_reference(folder):
    return {k: np.load(folder / "reference" / f"{k}.npy") for k in ("input", "logits", "distances", "anomaly")}
