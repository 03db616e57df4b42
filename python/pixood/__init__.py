"""pixood: PixOOD pixel-level anomaly detection (the C++ library) for Python.

    import numpy as np, pixood
    m = pixood.Model("m.pixood")
    s = m.session(backend="cpu", precision="bf16", threads=2)
    r = s.detect(image)          # uint8 [H, W, 3] RGB, or float32 [H, W, 3] in [0, 1]
    r.anomaly                    # float32 [H, W], a view of the result's memory

Errors are pixood.Error (the library's failures) and pixood.ArgumentError (a ValueError: bad arguments), with the
library's message. docs/python.md has the whole API.
"""
from . import metrics
from ._pixood import (ArgumentError, Backbone, Detection, Error, McapWriter, Model, Session, available_backends,
                      backend_precisions, default_threads, load_rgb, set_default_threads, version)

__version__ = version()
__all__ = ["ArgumentError", "Backbone", "Detection", "Error", "McapWriter", "Model", "Session", "available_backends",
           "backend_precisions", "default_threads", "features", "load_rgb", "metrics", "set_default_threads",
           "version"]


def features(backbone, image, label, taps=(), rounding="paper", layout="hwc"):
    """`pixood features` in Python: `backbone.features(image, label, taps, rounding, layout)` (a Backbone from
    Backbone.load). image: uint8 [H, W, 3] RGB or float32 in [0, 1] ([H, W, 3], or [3, H, W] with layout="chw");
    it is resized to resolution label `label` and ImageNet-normalised as PixOOD does. Returns float32
    [len(taps), h, w, D] (taps () = the last block of each quarter)."""
    return backbone.features(image, label, list(taps), rounding, layout)
