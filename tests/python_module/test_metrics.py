"""pixood.metrics: against a NumPy transcription of scikit-learn's definitions, and against `pixood eval`.

References: average_precision_score (step sum over distinct thresholds, highest first), roc_auc_score (trapezoids
over the ROC points with ties collapsed), Fishyscapes FPR95 (FPR at the first point with TPR >= 0.95); scores are
float16-representable so the library's float16 histograms are exact. Tolerance 1e-12 (float64 summation order).
`pixood eval` (same build, --threads 1) report.json: equal exactly.
"""
import json
import pickle

import numpy as np
import pytest

from conftest import cli


def reference(scores, labels):
    valid = labels < 2
    s, y = scores[valid].astype(np.float64), labels[valid].astype(np.int64)
    order = np.argsort(-s, kind="stable")
    s, y = s[order], y[order]
    last = np.r_[np.nonzero(np.diff(s))[0], len(s) - 1]  # the last index of each distinct threshold
    tp = np.cumsum(y)[last]
    fp = (last + 1) - tp
    P, N = tp[-1], fp[-1]
    precision, recall = tp / (tp + fp), tp / P
    ap = float(np.sum(np.diff(np.r_[0, recall]) * precision))
    tpr, fpr = np.r_[0, tp / P], np.r_[0, fp / N]
    auroc = float(np.sum(np.diff(fpr) * (tpr[1:] + tpr[:-1]) / 2))
    fpr95 = float(fpr[np.argmax(tpr >= 0.95)])
    return ap, auroc, fpr95


def random_pixels(seed, n=20000):
    rng = np.random.default_rng(seed)
    labels = (rng.random(n) < 0.1).astype(np.uint8)
    scores = np.clip(rng.normal(0.4 + 0.3 * labels, 0.2), 0, 1).astype(np.float16).astype(np.float32)
    labels[rng.random(n) < 0.05] = 255  # void
    return scores, labels


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_functions_match_reference(pixood_module, seed):
    m = pixood_module.metrics
    scores, labels = random_pixels(seed)
    ap, auroc, fpr95 = reference(scores, labels)
    assert m.ap(scores, labels) == pytest.approx(ap, abs=1e-12)
    assert m.auroc(scores, labels) == pytest.approx(auroc, abs=1e-12)
    assert m.fpr95(scores, labels) == pytest.approx(fpr95, abs=1e-12)
    # Other label dtypes and shapes are accepted (values other than 0 / 1 are void).
    assert m.ap(scores.reshape(100, 200), labels.astype(np.int64).reshape(100, 200)) == m.ap(scores, labels)
    assert np.isnan(m.ap(scores, np.zeros_like(labels)))  # no positive: undefined


def test_accumulator_merge_and_pickle(pixood_module):
    m = pixood_module.metrics
    whole = m.PixelAccumulator()
    parts = [m.PixelAccumulator(), m.PixelAccumulator()]
    for i in range(6):
        scores, labels = random_pixels(10 + i, 5000)
        whole.add(scores, labels, f"f{i}")
        parts[i % 2].add(scores, labels, f"f{i}")
    shipped = pickle.loads(pickle.dumps(parts[1]))
    assert shipped.frames == 3 and shipped.positives == parts[1].positives
    assert np.array_equal(shipped.counts(), parts[1].counts())
    parts[0].merge(shipped)
    assert parts[0].metrics() == whole.metrics() and parts[0].frames == 6
    assert parts[0].metrics("ood_metrics") == whole.metrics("ood_metrics")
    with pytest.raises(pixood_module.ArgumentError):
        parts[0].merge(parts[0])


def test_accumulator_errors(pixood_module):
    m = pixood_module.metrics
    acc = m.PixelAccumulator()
    scores, labels = random_pixels(3, 100)
    bad = scores.copy()
    bad[7] = np.nan
    labels[7] = 1
    with pytest.raises(pixood_module.Error, match="frame7: score of pixel 7 is NaN"):
        acc.add(bad, labels, "frame7")
    assert acc.frames == 0 and acc.positives == 0  # left as it was
    with pytest.raises(pixood_module.ArgumentError, match="dtype"):
        acc.add(scores.astype(np.float64), labels)
    with pytest.raises(pixood_module.ArgumentError, match="values but labels"):
        acc.add(scores, labels[:50])
    with pytest.raises(pixood_module.ArgumentError, match="contiguous"):
        acc.add(scores[::2], labels[::2])
    with pytest.raises(pixood_module.ArgumentError, match="compat"):
        acc.metrics("sklearn")
    with pytest.raises(pixood_module.Error, match="smiyc"):
        acc.metrics("smiyc")
    with pytest.raises(pixood_module.ArgumentError, match="SMIYC"):
        pickle.dumps(m.PixelAccumulator(smiyc_bins=True))
    with pytest.raises(pixood_module.ArgumentError, match="shape"):
        m.ap(scores, labels[:10])


def test_accumulator_equals_pixood_eval(pixood_module, model, dataset, work):
    """Session maps + the eval dataset's ground truth (pixood_tools' reader) pooled in Python == the CLI report."""
    from pixood._pixood import tools
    root = dataset / "eval"
    out = work / "eval_metrics"
    cli("eval", "--dataset", "folder", "--root", root, "--model", model, "--threads", "1", "--out", out)
    want = json.loads((out / "report.json").read_text())["runs"][0]["metrics"]["exact"]
    ds = tools.EvalDataset("folder", str(root), protocols=["labels"])
    s = pixood_module.Model(str(model)).session(threads=1)
    acc = pixood_module.metrics.PixelAccumulator()
    for i, f in enumerate(ds.frames):
        gt, = ds.ground_truth(i, ["labels"])
        acc.add(s.detect(pixood_module.load_rgb(f["image_path"]), layout="chw").anomaly, gt, f["id"])
    got = acc.metrics()
    got.pop("compat")
    assert got == want and acc.frames == 6
