#!/usr/bin/env python3
"""Regenerates tests/fixtures/metrics/: random datasets plus the metric values that scikit-learn, ood_metrics and
NumPy re-implementations of the SMIYC pixel and segment metrics (docs/ground-truth.md#pixel-metrics) give.

Usage: python scripts/make_metrics_fixtures.py [out_dir]   (needs numpy, scipy, scikit-learn, ood-metrics)

Per dataset NAME: NAME.f32 (float32 scores, little-endian, frames one after another, row-major) and NAME.u8
(labels: 0 negative, 1 positive, 255 void). expected.json lists the frames and the expected values.
Scores are float16 values (stored as float32), so the C++ float16 histogram is exact on them.
"""
import json
import sys
from pathlib import Path

import os
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from script_deps import require  # noqa: E402
require(os.path.basename(__file__), "numpy>=1.22", "ood_metrics", "scipy>=1.8", "sklearn>=1.0")

import numpy as np
import ood_metrics
from scipy import ndimage
from sklearn.metrics import average_precision_score, roc_auc_score

TPR = 0.95


def f16(x):
    return np.asarray(x, dtype=np.float64).astype(np.float16)


# ---------------------------------------------------------------- exact curve (sklearn / Fishyscapes) -------------
def exact_curve(scores, positive):
    """Cumulative (TP, FP) at every distinct score, highest first, and that score."""
    values, inverse = np.unique(scores.astype(np.float64), return_inverse=True)
    pos = np.bincount(inverse, weights=positive, minlength=values.size)[::-1]
    neg = np.bincount(inverse, weights=~positive, minlength=values.size)[::-1]
    return np.cumsum(pos), np.cumsum(neg), values[::-1]


def first_tpr95(tp, fp, thr, P, N):
    tpr = tp / P
    i = int(np.searchsorted(tpr, TPR))  # first point with TPR >= 0.95 (no interpolation)
    return dict(fpr95=fp[i] / N, fpr95_threshold=float(thr[i]), tpr95_reached=bool(not (tp[i] == P and fp[i] == N)))


def best_f1(tp, fp, thr, P):
    f1 = 2 * tp / (2 * tp + fp + (P - tp))
    i = int(np.nanargmax(f1))
    return dict(best_f1=float(f1[i]), best_f1_threshold=float(thr[i]))


def exact_metrics(scores, labels):
    valid = labels < 2
    s = scores[valid].astype(np.float64)
    y = labels[valid] == 1
    tp, fp, thr = exact_curve(s, y)
    P, N = float(y.sum()), float((~y).sum())
    out = dict(positives=int(P), negatives=int(N), curve_points=int(tp.size),
               ap=float(average_precision_score(y, s)), auroc=float(roc_auc_score(y, s)))
    # The own curve must agree with sklearn before its FPR95 / F1 are trusted.
    own_ap = np.sum(np.diff(np.concatenate([[0], tp])) / P * tp / (tp + fp))
    assert abs(own_ap - out["ap"]) < 1e-12, (own_ap, out["ap"])
    out.update(first_tpr95(tp, fp, thr, P, N))
    out.update(best_f1(tp, fp, thr, P))
    ood = dict(ap=float(ood_metrics.aupr(s, y)), auroc=float(ood_metrics.auroc(s, y)),
               fpr95=float(ood_metrics.fpr_at_95_tpr(s, y)))
    return out, ood


# ---------------------------------------------------------------- SMIYC PixBinaryClass (numpy 1.23 dtypes) --------
def aheapsort_numpy(v, idx, lo, n):
    """Sorts idx[lo:lo+n] by v like numpy's argsort kind 'heapsort' (1-based heap over that slice)."""
    def sift(i, top, item):
        j = 2 * i
        while j <= top:
            if j < top and v[idx[lo + j - 1]] < v[idx[lo + j]]:
                j += 1
            if v[item] < v[idx[lo + j - 1]]:
                idx[lo + i - 1] = idx[lo + j - 1]
                i, j = j, 2 * j
            else:
                break
        idx[lo + i - 1] = item
    for l in range(n >> 1, 0, -1):
        sift(l, n, idx[lo + l - 1])
    while n > 1:
        item = idx[lo + n - 1]
        idx[lo + n - 1] = idx[lo]
        n -= 1
        sift(1, n, item)


def argsort_numpy123(values):
    """np.argsort(values) (kind 'quicksort') as numpy < 1.25 computes it for float64: introsort, median-of-3 pivot,
    insertion sort below 17 elements, heapsort past depth 2*floor(log2 n). Its order of equal values decides
    which entry SMIYC keeps first; newer numpy on AVX-512 CPUs orders ties differently."""
    v = [float(x) for x in values]
    idx = list(range(len(v)))
    stack = []
    lo, hi = 0, len(v) - 1
    depth = 2 * (len(v).bit_length() - 1) if v else 0
    while True:
        if depth < 0:
            aheapsort_numpy(v, idx, lo, hi - lo + 1)
        else:
            while hi - lo > 15:
                mid = lo + ((hi - lo) >> 1)
                if v[idx[mid]] < v[idx[lo]]:
                    idx[mid], idx[lo] = idx[lo], idx[mid]
                if v[idx[hi]] < v[idx[mid]]:
                    idx[hi], idx[mid] = idx[mid], idx[hi]
                if v[idx[mid]] < v[idx[lo]]:
                    idx[mid], idx[lo] = idx[lo], idx[mid]
                pivot = v[idx[mid]]
                i, j = lo, hi - 1
                idx[mid], idx[j] = idx[j], idx[mid]
                while True:
                    i += 1
                    while v[idx[i]] < pivot:
                        i += 1
                    j -= 1
                    while pivot < v[idx[j]]:
                        j -= 1
                    if i >= j:
                        break
                    idx[i], idx[j] = idx[j], idx[i]
                idx[i], idx[hi - 1] = idx[hi - 1], idx[i]
                depth -= 1
                if i - lo < hi - i:
                    stack.append((i + 1, hi, depth))
                    hi = i - 1
                else:
                    stack.append((lo, i - 1, depth))
                    lo = i + 1
            for i in range(lo + 1, hi + 1):
                item, j = idx[i], i
                while j > lo and v[item] < v[idx[j - 1]]:
                    idx[j] = idx[j - 1]
                    j -= 1
                idx[j] = item
        if not stack:
            break
        lo, hi, depth = stack.pop()
    return np.array(idx, dtype=np.int64)


def smiyc_frame_bins(scores16, labels):
    """Lower bin edges and per-bin (positives, negatives) of one frame, highest bin first as SMIYC concatenates
    them: 'percentiles' strategy, 768 bins."""
    valid = labels < 2
    p = scores16[valid]
    y = labels[valid] == 1
    if p.size == 0:
        return None  # SMIYC itself fails on a frame without valid pixels
    pos, neg = p[y], p[~y]
    vmin, vmax = p.min(), p.max()
    vrange = np.float16(vmax - vmin)  # float16 arithmetic
    eps = max(float(vrange) * 1e-2, 1e-2)  # float64 in numpy 1.23 (numpy 2 would keep float16)
    parts = [np.array([float(vmin) - eps, float(vmax) + eps])]
    for c in (pos, neg):
        if c.size:
            parts.append(np.quantile(c, np.linspace(0, 1, min(384, c.size))))
    edges = np.unique(np.concatenate(parts))
    tp_rel, _ = np.histogram(pos, bins=edges)
    fp_rel, _ = np.histogram(neg, bins=edges)
    return edges[:-1][::-1], tp_rel[::-1], fp_rel[::-1]


def smiyc_metrics(frames):
    bins = [b for b in (smiyc_frame_bins(s, l) for s, l in frames) if b is not None]
    thr = np.concatenate([b[0] for b in bins])
    tp_rel = np.concatenate([b[1] for b in bins]).astype(np.float64)
    fp_rel = np.concatenate([b[2] for b in bins]).astype(np.float64)
    P = float(tp_rel.sum())
    N = float(fp_rel.sum())
    order = argsort_numpy123(thr)[::-1]
    thr = thr[order]
    tp = np.cumsum(tp_rel[order])
    fp = np.cumsum(fp_rel[order])
    keep = np.concatenate([[0], np.nonzero(thr[:-1] != thr[1:])[0], [thr.size - 1]])
    tp, fp, thr = tp[keep], fp[keep], thr[keep]
    if tp[0] != 0 or fp[0] != 0:
        tp, fp, thr = np.r_[0, tp], np.r_[0, fp], np.r_[thr.max() + 1, thr]
    if tp[-1] != P or fp[-1] != N:
        tp, fp, thr = np.r_[tp, P], np.r_[fp, N], np.r_[thr, thr.max() - 1]
    tpr, fpr = tp / P, fp / N
    n_pred = tp + fp
    precision = np.ones_like(tp)
    precision[n_pred > 0] = tp[n_pred > 0] / n_pred[n_pred > 0]
    out = dict(positives=int(P), negatives=int(N), curve_points=int(tp.size),
               ap=float(np.sum(np.diff(tpr) * precision[1:])),
               auroc=float(np.sum(np.diff(fpr) * (tpr[1:] + tpr[:-1]) / 2.0)))
    out.update(first_tpr95(tp, fp, thr, P, N))
    out.update(best_f1(tp, fp, thr, P))
    return out


# ---------------------------------------------------------------- SMIYC SegEval (set formulation of §1.4) ---------
STRUCT = np.ones((3, 3), dtype=np.uint8)
TAUS = np.linspace(0.25, 0.75, 11)


def segments_frame(scores16, labels, threshold, segsize, instsize):
    void = labels > 1
    pred = (scores16 > np.float16(threshold)) & ~void  # numpy 1.23 compares float16 with the rounded threshold
    inst, n_inst = ndimage.label(labels == 1, STRUCT)
    seg, n_seg = ndimage.label(pred, STRUCT)
    small_seg = np.bincount(seg.ravel(), minlength=n_seg + 1) < segsize
    small_seg[0] = False
    seg[small_seg[seg]] = 0
    roi = ~(void | (np.bincount(inst.ravel(), minlength=n_inst + 1) < instsize)[inst])
    siou_gt, siou_pred, ppv = [], [], []
    for k in np.unique(inst[roi & (inst > 0)]):
        kk = roi & (inst == k)
        touching = np.unique(seg[kk])
        khat = roi & np.isin(seg, touching[touching > 0])
        a = khat & (inst > 0) & (inst != k)
        siou_gt.append((kk & khat).sum() / ((kk | khat) & ~a).sum())
    for j in np.unique(seg[roi & (seg > 0)]):
        sj = roi & (seg == j)
        touching = np.unique(inst[sj])
        g = roi & np.isin(inst, touching[touching > 0])
        a = g & (seg > 0) & (seg != j)
        inter = (sj & g).sum()
        ppv.append(inter / sj.sum())
        siou_pred.append(inter / ((sj | g) & ~a).sum())
    return np.array(siou_gt), np.array(siou_pred), np.array(ppv)


def segments_metrics(frames, threshold, segsize, instsize):
    per = [segments_frame(s, l, threshold, segsize, instsize) for s, l in frames]
    gt = np.concatenate([p[0] for p in per])
    sp = np.concatenate([p[1] for p in per])
    pv = np.concatenate([p[2] for p in per])
    tp = [int(np.count_nonzero(gt >= t)) for t in TAUS]
    fn = [int(np.count_nonzero(gt < t)) for t in TAUS]
    fp = [int(np.count_nonzero(pv < t)) for t in TAUS]
    f1 = [2 * a / (2 * a + b + c) for a, b, c in zip(tp, fn, fp)]
    return dict(tp=tp, fn=fn, fp=fp, f1=f1, mean_f1=sum(f1) / len(f1), siou_gt=float(gt.mean()),
                siou_pred=float(sp.mean()), ppv=float(pv.mean()), gt_instances=int(gt.size),
                pred_segments=int(pv.size), siou_gt_values=[float(v) for v in per[0][0]],
                ppv_values=[float(v) for v in per[0][2]])


# ---------------------------------------------------------------- random data -------------------------------------
def labels_with(rng, shape, pos_rate, void_rate):
    u = rng.random(shape)
    return np.where(u < void_rate, 255, np.where(u < void_rate + pos_rate, 1, 0)).astype(np.uint8)


def pixel_datasets(rng):
    d = {}
    frames = []
    for h, w in [(31, 47), (64, 48), (17, 5), (40, 40), (50, 30)]:
        frames.append((f16(rng.random((h, w))), labels_with(rng, (h, w), 0.1, 0.05)))
    d["uniform"] = frames

    frames = []
    levels = np.array([0, 0.125, 0.25, 0.5, 0.75, 0.875, 1.0])
    for h, w in [(30, 40), (25, 25), (12, 60)]:
        idx = rng.integers(0, levels.size, (h, w))
        lab = (rng.random((h, w)) < 0.05 + 0.6 * idx / levels.size).astype(np.uint8)
        lab[rng.random((h, w)) < 0.1] = 255
        frames.append((f16(levels[idx]), lab))
    d["ties"] = frames

    frames = []
    for _ in range(4):
        h, w = 96, 128
        lab = labels_with(rng, (h, w), 0.003, 0.2)
        s = np.where(lab == 1, rng.beta(5, 2, (h, w)), rng.beta(2, 5, (h, w)))
        frames.append((f16(s), lab))
    d["skewed"] = frames

    frames = []
    for h, w in [(40, 50), (33, 21)]:
        lab = labels_with(rng, (h, w), 0.25, 0.1)
        s = rng.normal(0, 800, (h, w)) + 400 * (lab == 1)
        s[rng.random((h, w)) < 0.05] = 0.0
        s[rng.random((h, w)) < 0.05] = -0.0
        frames.append((f16(s), lab))
    d["wide"] = frames

    frames = []
    for h, w in [(20, 30), (16, 16), (10, 40)]:
        lab = labels_with(rng, (h, w), 0.2, 0.05)
        s = np.where(lab == 1, rng.random((h, w)) < 0.9, rng.random((h, w)) < 0.05).astype(np.float64)
        frames.append((f16(s), lab))
    d["binary"] = frames

    frames = []
    s = f16(rng.random((20, 20)))
    frames.append((s, np.zeros((20, 20), np.uint8)))  # no positives
    frames.append((f16(rng.random((8, 8))), np.full((8, 8), 255, np.uint8)))  # all void
    frames.append((f16(0.5 + 0.5 * rng.random((6, 7))), np.ones((6, 7), np.uint8)))  # only positives
    frames.append((f16(rng.random((1, 1))), np.ones((1, 1), np.uint8)))  # a single valid pixel
    frames.append((f16(rng.random((1, 2))), np.array([[0, 1]], np.uint8)))
    frames.append((f16(rng.random((15, 15))), labels_with(rng, (15, 15), 0.3, 0.3)))
    d["edge_frames"] = frames

    frames = []
    for _ in range(5):
        h, w = 30, 30
        lab = labels_with(rng, (h, w), 0.15, 0.05)
        logits = rng.normal(0, 6, (h, w)) + 8 * (lab == 1)
        frames.append((f16(1 / (1 + np.exp(-logits))), lab))  # many exact 0 and 1: frames share their top edge
    d["saturated"] = frames

    frames = []
    for _ in range(3):
        h, w = 40, 40
        lab = labels_with(rng, (h, w), 0.1, 0.0)
        s = np.where(lab == 1, rng.random((h, w)) * 0.6, rng.random((h, w)))  # TPR 0.95 only near the bottom
        s[(lab == 1) & (rng.random((h, w)) < 0.2)] = 0.0
        s[(lab == 0) & (rng.random((h, w)) < 0.3)] = 0.0
        frames.append((f16(s), lab))
    d["low_tpr"] = frames
    return d


def blob_frame(rng, h, w, n_obj, r_range):
    lab = np.zeros((h, w), np.uint8)
    score = rng.uniform(0, 0.45, (h, w))
    yy, xx = np.mgrid[0:h, 0:w]
    for _ in range(n_obj):
        cy, cx = rng.uniform(0, h), rng.uniform(0, w)
        ry, rx = rng.uniform(*r_range, 2)
        obj = ((yy - cy) / ry) ** 2 + ((xx - cx) / rx) ** 2 <= 1
        lab[obj] = 1
        kind = rng.integers(0, 4)
        if kind == 0:  # prediction roughly on the object
            dy, dx = rng.normal(0, 0.3 * ry), rng.normal(0, 0.3 * rx)
            pred = ((yy - cy - dy) / ry) ** 2 + ((xx - cx - dx) / rx) ** 2 <= rng.uniform(0.5, 1.5)
        elif kind == 1:  # split in two by a gap
            pred = obj & (np.abs(xx - cx) > 1.5)
        elif kind == 2:  # a larger blob that may reach neighbours
            pred = ((yy - cy) / (1.8 * ry)) ** 2 + ((xx - cx) / (1.8 * rx)) ** 2 <= 1
        else:  # missed
            pred = np.zeros_like(obj)
        score[pred] = rng.uniform(0.5, 1.0, pred.sum())
    for _ in range(n_obj // 2):  # false-positive blobs
        cy, cx, r = rng.uniform(0, h), rng.uniform(0, w), rng.uniform(*r_range)
        fp = (yy - cy) ** 2 + (xx - cx) ** 2 <= r * r
        score[fp] = rng.uniform(0.5, 1.0, fp.sum())
    score[rng.random((h, w)) < 0.01] = 0.9  # salt: tiny segments for the size filter
    lab[:max(1, h // 10)] = 255  # void band
    y0, x0 = rng.integers(0, h // 2), rng.integers(0, w // 2)
    lab[y0:y0 + h // 6, x0:x0 + w // 5] = 255
    return f16(score), lab


def segment_datasets(rng):
    d = {}
    d["seg_obstacle"] = (dict(threshold=0.5, segsize=50, instsize=10),
                         [blob_frame(rng, 96, 128, 8, (2, 9)) for _ in range(5)])
    d["seg_anomaly"] = (dict(threshold=0.6, segsize=500, instsize=100),
                        [blob_frame(rng, 128, 192, 6, (12, 34)) for _ in range(3)])
    d["seg_small"] = (dict(threshold=0.4567, segsize=5, instsize=3),  # threshold not a float16: rounded first
                      [blob_frame(rng, 48, 64, 10, (1, 5)) for _ in range(4)])
    return d


def write_frames(out, name, frames):
    np.concatenate([s.astype("<f4").ravel() for s, _ in frames]).tofile(out / f"{name}.f32")
    np.concatenate([l.ravel() for _, l in frames]).astype(np.uint8).tofile(out / f"{name}.u8")
    return [dict(height=int(s.shape[0]), width=int(s.shape[1])) for s, _ in frames]


def main():
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parents[1] / "tests/fixtures/metrics"
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(20240611)
    doc = dict(generator="scripts/make_metrics_fixtures.py", numpy=np.__version__, pixel=[], segments=[])
    for name, frames in pixel_datasets(rng).items():
        scores = np.concatenate([s.ravel() for s, _ in frames])
        labels = np.concatenate([l.ravel() for _, l in frames])
        exact, ood = exact_metrics(scores, labels)
        doc["pixel"].append(dict(name=name, frames=write_frames(out, name, frames), exact=exact, ood_metrics=ood,
                                 smiyc=smiyc_metrics(frames)))
    for name, (cfg, frames) in segment_datasets(rng).items():
        exp = segments_metrics(frames, cfg["threshold"], cfg["segsize"], cfg["instsize"])
        doc["segments"].append(dict(name=name, frames=write_frames(out, name, frames), config=cfg, expected=exp))
    doc["siou_thresholds"] = [float(t) for t in TAUS]
    doc["argsort"] = []
    for n, k in [(10, 3), (17, 4), (120, 5), (700, 40), (3000, 7)]:
        values = rng.integers(0, k, n) * 0.5
        entry = dict(values=values.tolist(), quicksort=argsort_numpy123(values).tolist())
        heap = list(range(n))
        aheapsort_numpy(values.tolist(), heap, 0, n)
        entry["heapsort"] = heap
        if tuple(int(x) for x in np.__version__.split(".")[:2]) < (1, 25):  # the numpy these emulate: check them
            assert entry["quicksort"] == np.argsort(values).tolist()
            assert entry["heapsort"] == np.argsort(values, kind="heapsort").tolist()
        doc["argsort"].append(entry)
    (out / "expected.json").write_text(json.dumps(doc, separators=(",", ":")) + "\n")


if __name__ == "__main__":
    main()
