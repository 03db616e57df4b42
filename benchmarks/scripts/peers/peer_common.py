"""Pieces the peer scripts share: a stdlib PNG writer, wall-clock timing, OpenVINO sessions on an ONNX file, and
the original PixOOD N-P scoring in NumPy/SciPy (table construction and eval_neyman_pearson_task), so that every
script times the same code path.

Imported by the scripts in this folder (`python benchmarks/scripts/peers/X.py` puts the folder on sys.path). NumPy and
SciPy are imported where used: the PNG writer and the timers need neither.
"""

import statistics
import struct
import time
import zlib


def write_png_rgb8(path, width, height, raw_rows):
    """raw_rows: the image's scanlines, each a 0 byte (PNG filter "none") then width x RGB bytes."""
    def chunk(tag, data):
        c = struct.pack(">I", len(data)) + tag + data
        return c + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)
    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(bytes(raw_rows), 6)) + chunk(b"IEND", b"")
    with open(path, "wb") as f:
        f.write(png)


def timings_ms(fn, warmup, iters):
    """fn() `warmup` times untimed, then `iters` timed runs: their wall times in ms."""
    for _ in range(warmup):
        fn()
    ts = []
    for _ in range(iters):
        t0 = time.perf_counter()
        fn()
        ts.append((time.perf_counter() - t0) * 1e3)
    return ts


def median_ms(fn, warmup, iters):
    return statistics.median(timings_ms(fn, warmup, iters))


OPENVINO_PRECISIONS = ("f32", "bf16")


def openvino_session(onnx_path, precision, threads, model=None):
    """OpenVINO's CPU plugin on an ONNX file (the same graph as ONNX Runtime's), or on `model` (an openvino.Model,
    e.g. NNCF's int8 one): latency hint, `threads` inference threads, INFERENCE_PRECISION_HINT = precision ("f32"
    or "bf16"). Returns (run(inputs dict) -> outputs list, the precision the plugin reports after compiling,
    version). On a CPU without bf16 instructions the plugin may run f32 whatever the hint: the reported precision
    says which ran."""
    import openvino as ov
    core = ov.Core()
    config = {"PERFORMANCE_HINT": "LATENCY", "INFERENCE_NUM_THREADS": int(threads), "NUM_STREAMS": 1,
              "INFERENCE_PRECISION_HINT": precision}
    compiled = core.compile_model(model if model is not None else core.read_model(onnx_path), "CPU", config)
    request = compiled.create_infer_request()
    outputs = list(compiled.outputs)

    def run(inputs):
        res = request.infer(inputs)
        return [res[o].copy() for o in outputs]  # copies: the request may reuse its buffers

    effective = str(compiled.get_property("INFERENCE_PRECISION_HINT"))
    return run, effective, ov.get_version()


def np_table(p_c, p_ood):
    """The original's calibration table of one class on a grid: the likelihood ratio r = p_c / p_ood sorted, equal
    r skipped, midpoints between neighbours as nodes, the cumulative class mass as values; interp1d over
    [0, nodes, inf] -> [0, cumsum / sum, 1]. (Vectorised: the same arrays as the original's Python loop.)"""
    import numpy as np
    from scipy.interpolate import interp1d
    with np.errstate(divide="ignore", invalid="ignore"):
        r = p_c / p_ood
    rs = np.argsort(r)
    rr = r[rs]
    keep = rr[1:] != rr[:-1]
    xs = (0.5 * (rr[1:] + rr[:-1]))[keep]
    ys = np.cumsum(p_c[rs][1:][keep]) / np.sum(p_c)
    return interp1d(np.concatenate([[0.0], xs, [np.inf]]), np.concatenate([[0.0], ys, [1.0]]), kind="linear")


def np_score(logits, sims, means, covs, ood_cov, tables):
    """The original's eval_neyman_pearson_task (NumPy part): per class, the (logit, sim) pairs' density under the
    class Gaussian and under the OOD reference, and the class's table at their ratio. logits, sims: [P, C]."""
    import numpy as np
    from scipy.stats import multivariate_normal
    out = np.zeros_like(sims)
    for c in range(logits.shape[1]):
        z = np.stack([logits[:, c], sims[:, c]], axis=1)
        p1 = multivariate_normal.pdf(z, mean=means[c], cov=covs[c])
        p2 = multivariate_normal.pdf(z, mean=np.array([0, 0]), cov=ood_cov)
        with np.errstate(divide="ignore", invalid="ignore"):
            out[:, c] = tables[c](p1 / p2)
    return out
