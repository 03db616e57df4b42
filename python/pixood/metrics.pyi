from typing import Any

import numpy
import numpy.typing

from ._pixood.metrics import PixelAccumulator as PixelAccumulator

__all__ = ["PixelAccumulator", "ap", "auroc", "fpr95", "metrics"]

def metrics(scores: numpy.typing.ArrayLike, labels: numpy.typing.ArrayLike, compat: str = "exact") -> dict[str, Any]:
    """All metrics of one set of pixels (ap, auroc, fpr95, best_f1, thresholds, counts)."""

def ap(scores: numpy.typing.ArrayLike, labels: numpy.typing.ArrayLike, compat: str = "exact") -> float:
    """Average precision (sklearn's average_precision_score for compat='exact'); NaN without positives."""

def fpr95(scores: numpy.typing.ArrayLike, labels: numpy.typing.ArrayLike, compat: str = "exact") -> float:
    """False-positive rate at the first threshold reaching 95 % true positives (Fishyscapes)."""

def auroc(scores: numpy.typing.ArrayLike, labels: numpy.typing.ArrayLike, compat: str = "exact") -> float:
    """Area under the ROC curve (sklearn's roc_auc_score for compat='exact')."""
