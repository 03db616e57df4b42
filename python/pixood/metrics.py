"""Pixel-level anomaly metrics as `pixood eval` computes them (exact over float16-rounded scores).

ap / fpr95 / auroc take scores and labels of any shape (labels: 0 negative, 1 positive, anything else void) and
return fractions (NaN where undefined). PixelAccumulator streams frames, merges exactly (histogram counts add) and
pickles, so per-shard accumulators of a distributed run combine into the single-process numbers.
"""
import numpy as np

from ._pixood import ArgumentError
from ._pixood.metrics import PixelAccumulator, _metric

__all__ = ["PixelAccumulator", "ap", "auroc", "fpr95", "metrics"]


def _arrays(scores, labels):
    scores, labels = np.asarray(scores), np.asarray(labels)
    if scores.shape != labels.shape:
        raise ArgumentError(f"scores {scores.shape} and labels {labels.shape} differ in shape")
    if not np.issubdtype(scores.dtype, np.floating):
        raise ArgumentError(f"scores: dtype {scores.dtype} is not floating point")
    if labels.dtype == np.bool_:
        labels = labels.astype(np.uint8)
    elif not np.issubdtype(labels.dtype, np.integer):
        raise ArgumentError(f"labels: dtype {labels.dtype} is not integer or bool")
    elif labels.dtype != np.uint8:
        labels = np.where((labels >= 0) & (labels <= 1), labels, 255).astype(np.uint8)
    return np.ascontiguousarray(scores, np.float32), np.ascontiguousarray(labels)


def metrics(scores, labels, compat="exact"):
    """All metrics of one set of pixels as a dict (ap, auroc, fpr95, best_f1, thresholds, counts)."""
    return _metric(*_arrays(scores, labels), compat)


def ap(scores, labels, compat="exact"):
    """Average precision (sklearn's average_precision_score for compat='exact')."""
    return metrics(scores, labels, compat)["ap"]


def fpr95(scores, labels, compat="exact"):
    """False-positive rate at the first threshold reaching 95 % true positives (Fishyscapes)."""
    return metrics(scores, labels, compat)["fpr95"]


def auroc(scores, labels, compat="exact"):
    """Area under the ROC curve (sklearn's roc_auc_score for compat='exact')."""
    return metrics(scores, labels, compat)["auroc"]
