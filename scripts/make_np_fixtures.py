#!/usr/bin/env python3
"""Parity fixtures for the Neyman-Pearson scoring stage (src/model/np_params.*, src/backend/scoring.*).

Ran with (PyPI): numpy==2.4.6, scipy==1.17.1 (python 3.11, CPU). Nothing is downloaded.

Usage:
    python scripts/make_np_fixtures.py --out tests/fixtures/scoring

Fits the original PixOOD N-P model (vojirt/PixOOD code/helpers/neyman_pearson.py, restated with the same
NumPy/SciPy calls: np.quantile, norm.rvs, np.cov, np.mean, multivariate_normal.pdf, np.argsort, interp1d)
on synthetic (logit, sim) data for 3 classes, on a reduced 150 x 150 calibration grid, and scores test
points with the original's evaluation code. Differences from a literal run of the original, all deliberate:
  * the grid's logit axis is built from float(max(logits)) in float64. With float32 logits, NumPy >= 2
    (NEP 50) would make that axis float32; NumPy 1.x, which the original ran on, makes it float64.
  * einops' "r c d -> (r c) d" is written as reshape(-1, 2) (identical: row-major, sim-major).
  * norm.rvs draws from a seeded global state (the original's is unseeded).
Where p_ood underflows to 0 the original's r = p_c / p_ood is +inf (p_c > 0) or NaN (0/0). SciPy 1.17's
interp1d delegates to np.interp, which returns the +inf node's 1.0 at r = inf and NaN at r = NaN. Besides the
original's scores the script stores `limit_scores`: equal to them where p_ood > 0, and where p_ood == 0 the
table at r = exp(logpdf_c - logpdf_ood) (overflow -> the last finite y), which is what pixood returns there
(it differs from the original's 1.0 at r = inf by 1 - last y, about 1e-15 here).
"""

import argparse
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from script_deps import require  # noqa: E402
require(os.path.basename(__file__), "numpy>=1.22", "scipy>=1.8")

import numpy as np
import scipy
from scipy.interpolate import interp1d
from scipy.stats import multivariate_normal, norm

C = 3
GRID_N = 150
DATA_SEED = 20240611
OOD_SEED = 7
# In-class logit mean / std and sim shape per class (realistic decoder logits, prototype similarities).
LOGIT_MEAN = [9.0, 12.0, 14.5]
LOGIT_STD = [2.2, 3.0, 4.0]
SIM_CENTRE = [1.1, 0.6, 0.9]   # sigmoid offset: sims concentrate in (0.3, 0.95)
SIM_SLOPE = [0.8, 0.5, 0.7]    # correlation of sim with the logit
N_PER_CLASS = [1500, 1300, 1700]
IGNORE_FRACTION = 0.05

KINDS = ["in", "near", "ood", "far_high", "far_low", "sim_edge", "grid_edge", "nan"]


def sigmoid(v):
    return 1.0 / (1.0 + np.exp(-v))


def make_training(rng):
    n_in = sum(N_PER_CLASS)
    n_ign = int(round(n_in * IGNORE_FRACTION))
    labels = np.concatenate([np.full(k, c, np.uint8) for c, k in enumerate(N_PER_CLASS)]
                            + [np.full(n_ign, 255, np.uint8)])
    rng.shuffle(labels)
    n = labels.shape[0]
    # Off-class columns: low logits, low similarity.
    logits = rng.normal(-1.5, 2.5, size=(n, C))
    sims = 0.15 + 0.35 * sigmoid(rng.normal(0.0, 1.0, size=(n, C)))
    for c in range(C):
        idx = np.nonzero(labels == c)[0]
        zl = rng.normal(0.0, 1.0, size=idx.shape[0])
        logits[idx, c] = LOGIT_MEAN[c] + LOGIT_STD[c] * zl
        sims[idx, c] = 0.3 + 0.65 * sigmoid(SIM_CENTRE[c] + SIM_SLOPE[c] * zl
                                            + 0.6 * rng.normal(0.0, 1.0, size=idx.shape[0]))
    return labels, logits.astype(np.float32), sims.astype(np.float32)


def original_fit(labels, logits, nm_sim, num_classes, grid_num_samples):
    """The original estimate_neyman_pearson_task, step by step (inputs float32 as torch gives them)."""
    max_logit = float(np.max(logits))
    grid_data = np.meshgrid(np.linspace(-max_logit - 5, max_logit + 5, num=grid_num_samples),
                            np.linspace(0.0, 1, num=grid_num_samples))
    grid = np.stack(grid_data, axis=-1).reshape(-1, 2)

    logits_scales, nm_sim_scales = [], []
    for c in range(num_classes):
        mask = labels == c
        logits_scales.append(np.quantile(logits[mask, c], 0.9))
        nm_sim_scales.append(np.quantile(nm_sim[mask, c], 0.9))
    sigma_logit = np.mean(logits_scales) / 4.0
    sigma_sim = np.mean(nm_sim_scales) / 8.0
    np.random.seed(OOD_SEED)
    simulated = np.stack([norm.rvs(loc=0, scale=sigma_logit, size=10000),
                          norm.rvs(loc=0, scale=sigma_sim, size=10000)], axis=1)
    s_cov = np.cov(simulated.T)

    out = dict(max_logit=max_logit, logit_q90=[float(v) for v in logits_scales],
               sim_q90=[float(v) for v in nm_sim_scales], sigma_logit=float(sigma_logit),
               sigma_sim=float(sigma_sim), ood_cov=s_cov, means=[], means_f64=[], covs=[], tables=[],
               interp=[])
    for c in range(num_classes):
        mask = labels == c
        id_space = np.stack([logits[mask, c], nm_sim[mask, c]], axis=1)
        mean = np.mean(id_space, axis=0)   # float32, as in the original
        cov = np.cov(id_space.T)           # float64 (np.cov promotes)
        out["means"].append(mean)
        out["means_f64"].append(np.mean(id_space.astype(np.float64), axis=0))
        out["covs"].append(cov)
        p_c = multivariate_normal.pdf(grid, mean=mean, cov=cov, allow_singular=True)
        p_ood = multivariate_normal.pdf(grid, mean=np.array([0, 0]), cov=s_cov.copy(), allow_singular=True)
        r = p_c / p_ood
        rs_id = np.argsort(r)
        y_val, x_val = [], []
        for i in range(1, rs_id.shape[0]):
            if r[rs_id[i]] == r[rs_id[i - 1]]:
                continue
            x_val.append(0.5 * (r[rs_id[i]] + r[rs_id[i - 1]]))
            y_val.append(y_val[-1] + p_c[rs_id[i]] if y_val else p_c[rs_id[i]])
        y_val = np.array(y_val) / np.sum(p_c)
        out["tables"].append((np.array(x_val, np.float64), y_val))
        out["interp"].append(interp1d([0.0] + x_val + [np.inf], [0] + y_val.tolist() + [1.0], kind="linear"))
    return out


def original_eval(model, logits, nm_sim):
    """The original eval_neyman_pearson_task; also returns, per entry, 0 / 1 / 2 for r finite / inf / NaN."""
    scores = np.zeros(logits.shape, np.float64)
    ratio_class = np.zeros(logits.shape, np.uint8)
    for c in range(logits.shape[1]):
        z = np.stack([logits[:, c], nm_sim[:, c]], axis=1)
        p1 = multivariate_normal.pdf(z, mean=model["means"][c], cov=model["covs"][c])
        p2 = multivariate_normal.pdf(z, mean=np.array([0, 0]), cov=model["ood_cov"])
        with np.errstate(divide="ignore", invalid="ignore"):
            r = p1 / p2
            scores[:, c] = model["interp"][c](r)
        ratio_class[:, c] = np.where(np.isnan(r), 2, np.where(np.isinf(r), 1, 0))
    return scores, ratio_class


def limit_eval(model, logits, nm_sim, orig, ratio_class):
    """pixood's baseline where p_ood underflows: the ratio in log space, the last finite y beyond the table."""
    out = orig.copy()
    for c in range(logits.shape[1]):
        bad = ratio_class[:, c] != 0
        if not bad.any():
            continue
        z = np.stack([logits[bad, c], nm_sim[bad, c]], axis=1)
        lr = (multivariate_normal.logpdf(z, mean=model["means"][c], cov=model["covs"][c])
              - multivariate_normal.logpdf(z, mean=np.array([0, 0]), cov=model["ood_cov"]))
        with np.errstate(over="ignore"):
            r = np.exp(lr)
        x, y = model["tables"][c]
        vals = np.full(r.shape, y[-1])
        fin = np.isfinite(r)
        vals[fin] = model["interp"][c](r[fin])
        out[bad, c] = vals
    return out


def nan_candidates(model, c):
    """Pools of (logit, sim) points where the original's ratio is inf (p_ood underflows, p_c does not) or 0/0:
    0/0 with sims in [0, 1] (huge |logit|), and 0/0 with sims beyond 1 where the true ratio is huge."""
    ls = np.concatenate([-np.linspace(30.0, 2000.0, 4000), np.linspace(30.0, 2000.0, 4000)])
    ss = np.linspace(-5.0, 10.0, 301)
    z = np.stack(np.meshgrid(ls, ss), axis=-1).reshape(-1, 2).astype(np.float32)
    p1 = multivariate_normal.pdf(z, mean=model["means"][c], cov=model["covs"][c])
    p2 = multivariate_normal.pdf(z, mean=np.array([0, 0]), cov=model["ood_cov"])
    lr = (multivariate_normal.logpdf(z, mean=model["means"][c], cov=model["covs"][c])
          - multivariate_normal.logpdf(z, mean=np.array([0, 0]), cov=model["ood_cov"]))
    in_range = (z[:, 1] >= 0) & (z[:, 1] <= 1)
    both = (p1 == 0) & (p2 == 0)
    pools = [z[(p2 == 0) & (p1 > 0)], z[both & in_range], z[both & ~in_range & (lr > 0)]]
    return [p for p in pools if p.shape[0] > 0]


def make_tests(rng, model):
    m = model["max_logit"]
    per_kind = {"in": 120, "near": 40, "ood": 40, "far_high": 30, "far_low": 30, "sim_edge": 30,
                "grid_edge": 20, "nan": 40}
    rows_l, rows_s, rows_k = [], [], []
    cands = {c: nan_candidates(model, c) for c in range(C)}
    for k, count in per_kind.items():
        lg = np.zeros((count, C))
        sm = np.zeros((count, C))
        for c in range(C):
            mean, cov = model["means"][c].astype(np.float64), model["covs"][c]
            if k == "in":
                v = rng.multivariate_normal(mean, cov, size=count)
            elif k == "near":
                v = rng.multivariate_normal(mean, 4.0 * cov, size=count)
            elif k == "ood":
                v = np.stack([rng.normal(0.0, 3.0, count), rng.uniform(0.0, 1.0, count)], axis=1)
            elif k == "far_high":
                v = np.stack([rng.uniform(m + 5, m + 60, count), rng.uniform(0.0, 1.0, count)], axis=1)
            elif k == "far_low":
                v = np.stack([rng.uniform(-m - 60, -m - 5, count), rng.uniform(0.0, 1.0, count)], axis=1)
            elif k == "sim_edge":
                v = np.stack([rng.uniform(-m - 5, m + 5, count), rng.integers(0, 2, count).astype(float)], axis=1)
            elif k == "grid_edge":
                v = np.stack([np.where(rng.integers(0, 2, count) == 1, m + 5, -m - 5),
                              rng.uniform(0.0, 1.0, count)], axis=1)
            else:
                pools = cands[c]
                v = np.concatenate([p[rng.integers(0, p.shape[0], count // len(pools) + 1)] for p in pools])
                v = v[rng.permutation(v.shape[0])[:count]].astype(np.float64)
            if k != "nan":
                v[:, 1] = np.clip(v[:, 1], 0.0, 1.0)
            lg[:, c], sm[:, c] = v[:, 0], v[:, 1]
        rows_l.append(lg)
        rows_s.append(sm)
        rows_k.append(np.full(count, KINDS.index(k), np.uint8))
    return (np.concatenate(rows_l).astype(np.float32), np.concatenate(rows_s).astype(np.float32),
            np.concatenate(rows_k))


def write(out_dir, name, arr, dtype, index):
    a = np.ascontiguousarray(arr, dtype=dtype)
    a.astype(a.dtype.newbyteorder("<"), copy=False).tofile(os.path.join(out_dir, name))
    index["files"][name] = {"dtype": {np.float64: "f64", np.float32: "f32", np.uint8: "u8"}[dtype],
                            "shape": list(a.shape)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    rng = np.random.default_rng(DATA_SEED)
    labels, logits, sims = make_training(rng)
    model = original_fit(labels, logits, sims, C, GRID_N)
    t_logits, t_sims, t_kind = make_tests(rng, model)
    orig, ratio_class = original_eval(model, t_logits, t_sims)
    limit = limit_eval(model, t_logits, t_sims, orig, ratio_class)
    n_nan = int(np.sum(~np.isfinite(orig)))
    n_inf = int(np.sum(ratio_class == 1))
    if n_nan == 0 or n_inf == 0 or not np.all(np.isfinite(limit)):
        sys.exit("expected some inf ratios, some NaN original scores, and finite limits")

    index = {"generator": "scripts/make_np_fixtures.py", "numpy": np.__version__, "scipy": scipy.__version__,
             "classes": C, "grid_n": GRID_N, "data_seed": DATA_SEED, "ood_seed": OOD_SEED,
             "max_logit": model["max_logit"], "logit_q90": model["logit_q90"], "sim_q90": model["sim_q90"],
             "sigma_logit": model["sigma_logit"], "sigma_sim": model["sigma_sim"], "kinds": KINDS,
             "nan_original_scores": n_nan, "inf_ratios": n_inf, "files": {}}
    write(args.out, "train_labels.u8", labels, np.uint8, index)
    write(args.out, "train_logits.f32", logits, np.float32, index)
    write(args.out, "train_sims.f32", sims, np.float32, index)
    write(args.out, "class_means.f64", np.stack(model["means"]).astype(np.float64), np.float64, index)
    write(args.out, "class_means_f64.f64", np.stack(model["means_f64"]), np.float64, index)
    write(args.out, "class_covs.f64", np.stack(model["covs"]), np.float64, index)
    write(args.out, "ood_cov.f64", model["ood_cov"], np.float64, index)
    for c, (x, y) in enumerate(model["tables"]):
        write(args.out, f"table{c}_x.f64", x, np.float64, index)
        write(args.out, f"table{c}_y.f64", y, np.float64, index)
    write(args.out, "test_logits.f32", t_logits, np.float32, index)
    write(args.out, "test_sims.f32", t_sims, np.float32, index)
    write(args.out, "test_kind.u8", t_kind, np.uint8, index)
    write(args.out, "orig_scores.f64", orig, np.float64, index)
    write(args.out, "limit_scores.f64", limit, np.float64, index)
    write(args.out, "orig_ratio_class.u8", ratio_class, np.uint8, index)
    with open(os.path.join(args.out, "index.json"), "w") as f:
        json.dump(index, f, indent=1)
        f.write("\n")
    print(f"{len(labels)} training patches, tables {[len(t[0]) for t in model['tables']]} points, "
          f"{t_logits.shape[0]} test rows, {n_inf} inf ratios, {n_nan} NaN original scores, max_logit {model['max_logit']}, "
          f"sigma_logit {model['sigma_logit']}, sigma_sim {model['sigma_sim']}")


if __name__ == "__main__":
    main()
