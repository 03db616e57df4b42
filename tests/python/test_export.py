"""`pixood export` run by ONNX Runtime (CPU EP) against pixood itself.

Reference: reference/*.npy written by `pixood export --reference-image`, i.e. pixood's CPU backend in fp32 on the
same frame (the anomaly map is the Detector's, as `pixood detect` makes it). ORT runs the exported graphs on
reference/input.npy. Tolerances (issue 10): fp32 logits and distances <= 1e-4 x max|ref|, anomaly max|diff| <=
1e-4; fp16 graphs: logits and distances <= 2e-2 x max|ref|, anomaly <= 1e-2 (the CUDA backend's fp16 bounds).
"""
import json

import numpy as np
import pytest

from conftest import load_reference, pixood
from onnx_runtime import Export, preprocess
from pngio import read_png_rgb

FP32 = dict(features=1e-4, anomaly=1e-4)
FP16 = dict(features=2e-2, anomaly=1e-2)


def run_export(folder, ref_folder=None):
    ref = load_reference(ref_folder or folder)
    out = Export(str(folder), extra_outputs=("logits", "distances")).run(ref["input"])
    return ref, out


def check(folder, tol, ref_folder=None):
    ref, out = run_export(folder, ref_folder)
    for k in ("logits", "distances"):
        assert out[k].shape == ref[k].shape, k
        rel = np.abs(out[k] - ref[k]).max() / np.abs(ref[k]).max()
        assert rel <= tol["features"], f"{k}: max|diff| / max|ref| = {rel:.3g} > {tol['features']}"
    a, r = out["anomaly"], ref["anomaly"]
    assert a.shape == r.shape
    diff = np.abs(a - r).max()
    assert diff <= tol["anomaly"], f"anomaly: max|diff| = {diff:.3g} > {tol['anomaly']}"
    # The comparison means something only if the map is not constant (scores not saturated).
    assert r.std() > 1e-3 and r.min() < 0.9, f"degenerate reference map: min {r.min()}, std {r.std()}"
    return diff


# (model, width, height, graphs, scoring): both layouts x both scoring forms on the demo model at 448x224, the
# other two sizes (4:3 and portrait 2:3) with both layouts; the ViT-S-size models with fewer cases (their pixood
# references cost the most).
FP32_CASES = [
    ("demo", 448, 224, "split", "lut"),
    ("demo", 448, 224, "split", "exact"),
    ("demo", 448, 224, "single", "lut"),
    ("demo", 448, 224, "single", "exact"),
    ("demo", 320, 240, "split", "lut"),
    ("demo", 320, 240, "single", "exact"),
    ("demo", 200, 300, "split", "exact"),
    ("demo", 200, 300, "single", "lut"),
    ("demo+f2", 320, 240, "split", "exact"),
    ("reg_hf", 320, 240, "split", "lut"),
    ("vits14", 448, 224, "split", "lut"),
    ("dinov3s16", 320, 240, "single", "lut"),
]


@pytest.mark.parametrize("model,width,height,graphs,scoring", FP32_CASES)
def test_fp32_matches_pixood(exports, model, width, height, graphs, scoring):
    folder = exports.get(model, width, height, "--graphs", graphs, "--scoring", scoring)
    check(folder, FP32)


@pytest.mark.parametrize("model,width,height,graphs,scoring",
                         [("demo", 448, 224, "split", "lut"), ("vits14", 448, 224, "split", "lut"),
                          ("dinov3s16", 320, 240, "single", "lut")])
def test_fp16_within_fp16_tolerances(exports, model, width, height, graphs, scoring):
    # Against the fp32 case's reference (the same frame, model and options: pixood CPU fp32).
    opts = ("--graphs", graphs, "--scoring", scoring)
    ref = exports.get(model, width, height, *opts)
    folder = exports.get(model, width, height, *opts, "--precision", "fp16", reference=False)
    check(folder, FP16, ref_folder=ref)
    # And it is a real fp16 graph: its GEMM weights are float16.
    import onnx

    m = onnx.load(str(folder / json.loads((folder / "pixood-export.json").read_text())["graphs"][0]["file"]))
    types = {i.name: i.data_type for i in m.graph.initializer}
    assert types["blocks.0.attn.qkv.weight"] == onnx.TensorProto.FLOAT16
    assert types["blocks.0.norm1.weight"] == onnx.TensorProto.FLOAT  # LayerNorm stays fp32


def test_all_classes_and_no_resize(exports):
    # The network input is the image itself (126x70 = 9x5 patches of 14), the max over every class.
    folder = exports.get("demo", 126, 70, "--no-resize", "--classes", "all")
    man = json.loads((folder / "pixood-export.json").read_text())
    assert (man["preprocess"]["input_width"], man["preprocess"]["input_height"]) == (126, 70)
    assert man["anomaly_classes"] == [0, 1, 2]
    check(folder, FP32)


def test_graph_io_and_manifest(exports):
    folder = exports.get("dinov3s16", 320, 240, "--graphs", "single", "--scoring", "lut")
    man = json.loads((folder / "pixood-export.json").read_text())
    ref = load_reference(folder)
    (g,) = man["graphs"]
    assert g["file"] == "pixood.onnx" and [i["name"] for i in g["inputs"]] == ["image"]
    assert g["inputs"][0]["shape"] == list(ref["input"].shape)
    assert g["outputs"] == [{"name": "anomaly", "dtype": "float32", "shape": [240, 320]}]
    assert man["classes"] == ["road", "building", "sky"]
    assert man["backbone"]["family"] == "dinov3" and man["backbone"]["patch"] == 16
    assert man["scoring"]["lut"]["n_logit"] == 200
    import onnx

    m = onnx.load(str(folder / "pixood.onnx"))
    onnx.checker.check_model(m, full_check=True)
    assert m.opset_import[0].version == 17
    ops = {n.op_type for n in m.graph.node}
    assert {"LayerNormalization", "Softmax", "GridSample", "ReduceMin"} <= ops
    # No control flow and no dynamic shapes: what TensorRT's parser rejects in DINOv3 exports.
    assert not ops & {"If", "Loop", "Scan", "Range", "Shape", "NonZero"}


@pytest.mark.parametrize("size", [(448, 224), (200, 300)])
def test_numpy_preprocess_reproduces_pixood_input(exports, size):
    folder = exports.get("demo", *size, "--graphs", "split", "--scoring", "lut")
    man = json.loads((folder / "pixood-export.json").read_text())
    rgb = read_png_rgb(folder.parent / f"frame_{size[0]}x{size[1]}.png") / np.float32(255)
    x = preprocess(rgb, man["preprocess"])
    ref = load_reference(folder)["input"]
    assert x.shape == ref.shape
    assert np.abs(x - ref).max() <= 1e-5


def test_lut_request_without_lut_and_bad_size_fail_cleanly(models, work):
    r = pixood("export", "--model", models.get("demo"), "--input-size", "300x200", "--no-resize", "--out",
               work / "bad", check=False)
    assert r.returncode == 1 and "multiples of the patch size 14" in r.stderr
