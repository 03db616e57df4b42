#!/usr/bin/env python3
"""Peer benchmark: the original PixOOD N-P scoring code path in NumPy/SciPy (eval_neyman_pearson_task).

Ran with (PyPI): numpy==2.4.6, scipy==1.17.1 (python 3.11, CPU).

Usage:
    python benchmarks/scripts/peers/scoring_scipy.py [--grid 2000] [--classes 19] [--patches 990 48510] [--threads 1]

Per class, as the original: np.stack the (logit, sim) column pair, two multivariate_normal.pdf calls (class and
OOD reference), r = p1 / p2, interp1d on the class's full-size calibration table (grid x grid nodes, ~4e6
points at 2000). The model is synthetic (realistic class clouds like src/model/np_synthetic.cpp, not the same
numbers); tables are built with the original's procedure, vectorised (argsort, skip equal r, midpoints, cumsum
/ sum: the same arrays as its Python loop). Prints the median wall time per call in ms for each patch count,
to set beside benchmarks/micro/bench_scoring.cpp (score/baseline_full is the like-for-like C++ run).
"""

import argparse
import os
import time


def parse():
    ap = argparse.ArgumentParser()
    ap.add_argument("--grid", type=int, default=2000)
    ap.add_argument("--classes", type=int, default=19)
    ap.add_argument("--patches", type=int, nargs="+", default=[990, 48510])
    ap.add_argument("--repeats", type=int, default=0, help="0: 21 for < 10 000 patches, else 7")
    ap.add_argument("--threads", type=int, default=1, help="BLAS/OpenMP threads (the original is serial)")
    return ap.parse_args()


ARGS = parse()
for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[var] = str(ARGS.threads)

import numpy as np  # noqa: E402
from scipy.stats import multivariate_normal, norm  # noqa: E402

from peer_common import np_score, np_table  # noqa: E402


def synthetic(rng, classes, per_class):
    n = classes * per_class
    labels = np.repeat(np.arange(classes, dtype=np.uint8), per_class)
    rng.shuffle(labels)
    mu, sd = 8 + 7 * rng.random(classes), 2 + 2 * rng.random(classes)
    centre, slope = 0.5 + 0.8 * rng.random(classes), 0.4 + 0.5 * rng.random(classes)
    logits = rng.normal(-1.5, 2.5, (n, classes))
    sims = 0.15 + 0.35 / (1 + np.exp(-rng.normal(0, 1, (n, classes))))
    for c in range(classes):
        idx = np.nonzero(labels == c)[0]
        z = rng.normal(0, 1, idx.size)
        logits[idx, c] = mu[c] + sd[c] * z
        sims[idx, c] = 0.3 + 0.65 / (1 + np.exp(-(centre[c] + slope[c] * z + 0.6 * rng.normal(0, 1, idx.size))))
    return labels, logits.astype(np.float32), sims.astype(np.float32)


def fit(labels, logits, sims, classes, grid_n):
    m = float(np.max(logits))
    grid = np.stack(np.meshgrid(np.linspace(-m - 5, m + 5, grid_n), np.linspace(0.0, 1, grid_n)), -1).reshape(-1, 2)
    lq = [np.quantile(logits[labels == c, c], 0.9) for c in range(classes)]
    sq = [np.quantile(sims[labels == c, c], 0.9) for c in range(classes)]
    s_cov = np.cov(np.stack([norm.rvs(0, np.mean(lq) / 4.0, 10000), norm.rvs(0, np.mean(sq) / 8.0, 10000)], 1).T)
    means, covs, tables = [], [], []
    p_ood = multivariate_normal.pdf(grid, mean=np.array([0, 0]), cov=s_cov, allow_singular=True)
    for c in range(classes):
        z = np.stack([logits[labels == c, c], sims[labels == c, c]], 1)
        means.append(np.mean(z, 0))
        covs.append(np.cov(z.T))
        p_c = multivariate_normal.pdf(grid, mean=means[-1], cov=covs[-1], allow_singular=True)
        tables.append(np_table(p_c, p_ood))
    return dict(means=means, covs=covs, ood_cov=s_cov, interp=tables)


def score(model, logits, nm_sim):
    """The original's eval_neyman_pearson_task (NumPy part)."""
    return np_score(logits, nm_sim, model["means"], model["covs"], model["ood_cov"], model["interp"])


def main():
    rng = np.random.default_rng(2024)
    np.random.seed(1)
    need = max(ARGS.patches)
    labels, logits, sims = synthetic(rng, ARGS.classes, 2000 + need // ARGS.classes + 1)
    fit_rows = 2000 * ARGS.classes
    t0 = time.perf_counter()
    model = fit(labels[:fit_rows], logits[:fit_rows], sims[:fit_rows], ARGS.classes, ARGS.grid)
    print(f"fit: {ARGS.classes} classes, {ARGS.grid}x{ARGS.grid} grid, "
          f"{len(model['interp'][0].x) - 2} table points (class 0), {time.perf_counter() - t0:.1f} s")
    for p in ARGS.patches:
        l, s = logits[fit_rows:fit_rows + p], sims[fit_rows:fit_rows + p]
        reps = ARGS.repeats or (21 if p < 10000 else 7)
        score(model, l, s)
        times = []
        for _ in range(reps):
            t = time.perf_counter()
            score(model, l, s)
            times.append(time.perf_counter() - t)
        print(f"scipy baseline, {p} patches x {ARGS.classes} classes: median {1e3 * np.median(times):.2f} ms "
              f"({reps} runs, threads {ARGS.threads})")


if __name__ == "__main__":
    main()
