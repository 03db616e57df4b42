"""Run a `pixood export` folder with ONNX Runtime: the manifest's preprocessing in NumPy, the graph(s), the map.

    from pixood.onnx_runtime import Export  # pip install .[onnx]; or this file alone: from onnx_runtime import Export
    ex = Export("out/")                       # reads pixood-export.json, opens the graphs
    x = ex.preprocess(rgb)                    # rgb: [H, W, 3] float32 in [0, 1] at the export's image size
    outputs = ex.run(x)                       # {"anomaly": [H, W], and with split graphs "logits", "distances"}

The preprocessing is PyTorch's interpolate(mode="bilinear", antialias=True, align_corners=False) written out as
per-axis weight matrices (the same taps pixood's backend/resample.cpp plans), then (x - mean) / std. It matches
pixood's own input to float rounding (tests/python/test_export.py checks it against reference/input.npy).
"""
import json
import os

import numpy as np


def aa_bilinear_matrix(n_in, n_out):
    """[n_out, n_in] float32 weights of the antialiased bilinear resize along one axis (triangle filter widened by
    in/out when shrinking; align_corners=False), as PyTorch's _compute_indices_min_size_weights_aa."""
    scale = np.float32(n_in / n_out)
    support = np.float32(scale) if scale >= 1 else np.float32(1.0)
    invscale = np.float32(1.0 / float(scale)) if scale >= 1 else np.float32(1.0)
    m = np.zeros((n_out, n_in), np.float32)
    for o in range(n_out):
        center = np.float32(float(scale) * (o + 0.5))
        xmin = max(int(float(center - support) + 0.5), 0)
        xmax = min(int(float(center + support) + 0.5), n_in)
        j = np.arange(xmin, xmax)
        offset = j.astype(np.float32) - center
        x = np.abs(((offset.astype(np.float64) + 0.5) * float(invscale)).astype(np.float32))
        w = np.where(x < 1, np.float32(1) - x, np.float32(0)).astype(np.float32)
        total = w.sum(dtype=np.float32)
        if total != 0:
            w = w / total
        m[o, xmin:xmax] = w
    return m


def preprocess(rgb, pre):
    """rgb [H, W, 3] float in [0, 1] → [1, 3, input_height, input_width] float32 (manifest 'preprocess')."""
    rgb = np.asarray(rgb, np.float32)
    h, w = pre["image_height"], pre["image_width"]
    if rgb.shape != (h, w, 3):
        raise ValueError(f"image is {rgb.shape[1]}x{rgb.shape[0]}, the export expects {w}x{h}")
    planes = rgb.transpose(2, 0, 1)
    oh, ow = pre["input_height"], pre["input_width"]
    if (oh, ow) != (h, w):
        # Horizontal pass, then vertical (the order of PyTorch's separable kernel).
        planes = planes @ aa_bilinear_matrix(w, ow).T
        planes = np.einsum("oh,chw->cow", aa_bilinear_matrix(h, oh), planes)
    mean = np.asarray(pre["mean"], np.float32)[:, None, None]
    std = np.asarray(pre["std"], np.float32)[:, None, None]
    return ((planes - mean) / std).astype(np.float32)[None]


class Export:
    def __init__(self, folder, threads=2, providers=("CPUExecutionProvider",), extra_outputs=()):
        import onnxruntime as ort

        self.folder = folder
        with open(os.path.join(folder, "pixood-export.json")) as f:
            self.manifest = json.load(f)
        so = ort.SessionOptions()
        so.intra_op_num_threads = threads
        so.inter_op_num_threads = 1
        self.sessions = []
        for g in self.manifest["graphs"]:
            path = os.path.join(folder, g["file"])
            model = path
            if extra_outputs:
                model = _with_outputs(path, extra_outputs)
            self.sessions.append((g, ort.InferenceSession(model, so, providers=list(providers))))

    def preprocess(self, rgb):
        return preprocess(rgb, self.manifest["preprocess"])

    def run(self, image_input):
        values = {"image": np.ascontiguousarray(image_input, np.float32)}
        for g, s in self.sessions:
            feeds = {i["name"]: values[i["name"]] for i in g["inputs"]}
            names = [o.name for o in s.get_outputs()]
            values.update(zip(names, s.run(names, feeds)))
        del values["image"]
        return values


def _with_outputs(path, names):
    """The serialised model with internal values `names` also declared as graph outputs (when present)."""
    import onnx

    m = onnx.load(path)
    produced = {o for n in m.graph.node for o in n.output}
    have = {o.name for o in m.graph.output}
    for name in names:
        if name in produced and name not in have:
            m.graph.output.append(onnx.helper.make_empty_tensor_value_info(name))
    return m.SerializeToString()
