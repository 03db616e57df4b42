"""Fixtures of the Python module's tests: the pixood CLI, a small fitted model on a random backbone, a folder
dataset with obstacle masks, two synthetic videos. Built once per test session. `import pixood` finds the build
tree's module (PYTHONPATH=build/python, set by CTest python.module)."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.append(os.path.join(ROOT, "tests", "python"))  # pngio (after PYTHONPATH: pixood is the build's)

from pngio import scene, write_png  # noqa: E402

PIXOOD = os.environ.get("PIXOOD_CLI", os.path.join(ROOT, "build", "pixood"))


def cli(*args, check=True, **kwargs):
    r = subprocess.run([PIXOOD, *map(str, args)], capture_output=True, text=True, **kwargs)
    if check and r.returncode != 0:
        raise AssertionError(f"pixood {' '.join(map(str, args))} failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")
    return r


def frame(i, width=448, height=224):
    """A street-like frame with a square obstacle (mask 1) on the road, the rest of the road 0, the rest void."""
    img, lab = scene(width, height, i)
    y, x = height * 5 // 8 + 3 * i, width // 3 + 7 * i
    img[y:y + 24, x:x + 24] = (230, 40, 200)
    mask = np.where(lab == 0, 0, 255).astype(np.uint8)
    mask[y:y + 24, x:x + 24] = 1
    return img, lab, mask


@pytest.fixture(scope="session")
def work(tmp_path_factory):
    return tmp_path_factory.mktemp("pymodule")


@pytest.fixture(scope="session")
def dataset(work):
    """Training frames (labels) and an eval folder dataset (images/ + masks/, obstacle masks)."""
    root = work / "dataset"
    for d in ("train/images", "train/labels", "eval/images", "eval/masks"):
        (root / d).mkdir(parents=True)
    for i in range(2):
        img, lab = scene(448, 224, i)
        write_png(root / "train/images" / f"f{i}.png", img)
        write_png(root / "train/labels" / f"f{i}.png", lab)
    for i in range(6):
        img, _, mask = frame(10 + i)
        write_png(root / "eval/images" / f"e{i}.png", img)
        write_png(root / "eval/masks" / f"e{i}.png", mask)
    (root / "train/classes.json").write_text(json.dumps({"classes": ["road", "building", "sky"]}))
    return root


@pytest.fixture(scope="session")
def model(work, dataset):
    """A model fitted (2 epochs) on a small random DINOv2-style backbone: scores are not saturated."""
    bb, out = work / "bb.safetensors", work / "m.pixood"
    cli("random-backbone", "--arch", "dinov2_vits14", "--embed-dim", "64", "--heads", "2", "--depth", "2", "--mlp",
        "128", "--layer-scale", "0.1", "--pos-scale", "0.1", "--seed", "1", "--out", bb)
    cli("fit", "--backbone", bb, "--dataset", "folder", "--root", dataset / "train", "--classes-file",
        dataset / "train/classes.json", "--size", "112", "--epochs", "2", "--lr", "1e-3", "--prototypes", "8",
        "--knn-epochs", "2", "--np-grid", "200", "--seed", "1", "--threads", "2", "--out", out)
    return out


@pytest.fixture(scope="session")
def drive(work):
    """Videos `pixood synth --video` writes (test_video.py, the docs examples), 224x112 at 10 frames/s: a short
    one (compared with the CLI) and a longer one (the early break, corrupt data)."""
    short, long = work / "drive.mp4", work / "drive30.mp4"
    cli("synth", "--out", work / "drive-world", "--frames", "6", "--width", "224", "--height", "112", "--anomalies",
        "--video", short)
    cli("synth", "--out", work / "drive30-world", "--frames", "30", "--width", "224", "--height", "112",
        "--video", long)
    return short, long


@pytest.fixture(scope="session")
def pixood_module():
    import pixood
    return pixood
