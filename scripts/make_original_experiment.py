#!/usr/bin/env python3
"""Builds a small experiment folder in the original PixOOD's structure, and the original's outputs on it.

Needs (PyPI): torch, numpy, scipy, pyyaml, and dinov2==0.0.1.dev2 installed with --no-deps (only its
pure-PyTorch model code is used: it runs the torch-hub DINOv2 forward, get_intermediate_layers, as the
original calls it). With --pixood-src also einops (the original's helpers import it).
Ran with: torch==2.15.0 (CPU), numpy==2.4.6, scipy==1.17.1, pyyaml==6.0.4, dinov2==0.0.1.dev2,
einops==0.8.2 (python 3.11). Nothing is downloaded.

Usage:
    python scripts/make_original_experiment.py --out /tmp/pixood-exp \
        --expected tests/fixtures/convert/expected [--pixood-src /path/to/vojirt-PixOOD-checkout]

The original (github.com/vojirt/PixOOD @ c52fdb0) is restated here, never copied; with --pixood-src its own
classes and functions are used where they run unchanged on current NumPy (see below), and the restated ones are
checked against them. What the folder holds, as the original writes it:

  parameters.yaml                     the PixOOD experiment's configuration, as yacs' cfg.dump() writes it
                                      (Saver.save_experiment_config), shaped like the released one
  code/config/dinov2_vit_l.yaml       the backbone + decoder configuration GROODNetKNMSoftMultiClass reads
                                      (grood.py: OUT_DIR/code/config/dinov2_vit_l.yaml, OUT_DIR = ./)
  checkpoints/checkpoint-backbone.pth the decoder (backbone_lp experiment's checkpoint-best.pth, as the README
                                      copies it): torch.save({'epoch', 'state_dict': the trainable parameters +
                                      buffers = decoder.{0,2}.{weight,bias} (1x1 Conv2d), 'optimizer',
                                      'best_pred', 'custom_data': {}, 'save_trainable_only': True})
  checkpoints/checkpoint-latest.pth   the PixOOD experiment: the same dict, 'state_dict' empty (everything is
                                      frozen), 'custom_data' = {kmeans_mc_models, kmeans_mc_models_train_loss,
                                      knn_model, all_knn_models, all_knn_models_stats, n_p_model}:
                                      knn_model = list of helpers.kmeans.OnlineKMeans (.clusters = the valid,
                                      de-whitened centres of a DiffKMeansMultiClassv2), n_p_model = a
                                      types.SimpleNamespace(class_means, class_covs, ood_estimate_means,
                                      ood_estimate_covs, ood_classes, interp_fnc) with scipy interp1d tables.

How it is made (grood.py GROODNetKNMSoftMultiClass.post_training: compute_nm_model then train_n_p_task):
  * backbone: the given torch-hub-layout checkpoint (default: the D=64, 3-block fixture backbone), run with the
    PyPI dinov2 DinoVisionTransformer; decoder: Conv2d(L*D, L*D, 1), GELU, Conv2d(L*D, C, 1) (dinov2.py
    DINOv2NetMultiScaleBaseline), random weights;
  * data: random smooth uint8 images at the label size; the "ground truth" of each patch is the decoder's
    arg-max class (a fake world in which every class has patches), 5% ignored (255);
  * prototypes: fit_nm_model restated step for step (DiffKMeansMultiClassv2 condensation, 100 epochs, AdamW,
    cosine LR, temperature schedule 0.5 -> 2, re-seeding, final assignment pruning, OnlineKMeans copies);
  * N-P model: estimate_neyman_pearson_task restated with NumPy 1.x semantics (the original ran on NumPy 1.21:
    the grid's logit axis is float64 from the float32 max logit; under NumPy 2's NEP 50 the same code would
    build a float32 axis) on the 2000 x 2000 grid; the loop's running sum is np.cumsum (the same sequential
    float64 additions). With --pixood-src the real function is run on float64 copies of the inputs (where both
    NumPy versions agree; np.Inf, removed in NumPy 2, is aliased to np.inf for the call) and the restated one
    must give the same tables bit for bit.

The original's outputs (written to --expected, float32 unless said):
  np_{set}_logits/_dists/_sims.npy [N, C]  fixed inputs of eval_neyman_pearson_task (sims = the original's
                                     dist2sim of the dists, float32) for the sets "clouds" (held-out patches)
                                     and "wide" (uniform over and beyond the calibration grid)
  np_{set}_scores.npy   [N, C] f64   its per-class scores before they are stored (interp1d in float64)
  np_{set}_scores_f32.npy [N, C]     what eval_neyman_pearson_task returns (its output array is float32)
  lut_nodes.npy [K, 3] uint16 (class, sim node i, logit node j), lut_values.npy [K] f64: the score at LUT grid
                                     nodes (200 x 200 over logit [-M-5, M+5], sim [0, 1], align_corners)
  proto_features.npy [N, D], proto_dists.npy [N, C] (knn_dist_min: torch.cdist, float32),
  proto_dists_f64.npy [N, C] f64 (the same distances in float64)
  decoder_features.npy [N, L*D], decoder_logits.npy [N, C]: the decoder on fixed tap features
  e2e_{k}_image.npy [3, H, W] uint8, e2e_{k}_anomaly.npy [H, W]: pixood.py PixOOD.evaluate (test transform,
                                     GROOD forward, eval_scale_factor 1, bilinear upsampling, 1 - max over
                                     eval_labels [0, 1]); e2e_{k}_scores.npy [h, w, C]: the patch-level scores
  expected.json                      structure (taps, label, classes, decoder shapes, ...), M, versions, files
"""

import argparse
import json
import os
import shutil
import sys
import types
import warnings
from functools import partial
from types import SimpleNamespace

os.environ.setdefault("XFORMERS_DISABLED", "1")
warnings.filterwarnings("ignore", message="xFormers")

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from script_deps import require  # noqa: E402
require(os.path.basename(__file__), "numpy>=1.22", "scipy>=1.8", "torch>=1.13", "yaml")

import numpy as np  # noqa: E402
import scipy  # noqa: E402
import torch  # noqa: E402
import torch.nn.functional as F  # noqa: E402
import yaml  # noqa: E402
from scipy.interpolate import interp1d  # noqa: E402
from scipy.stats import multivariate_normal, norm  # noqa: E402
from torch import nn  # noqa: E402

torch.set_num_threads(1)

ORIGINAL_COMMIT = "c52fdb0"
IMAGENET_MEAN = [0.485, 0.456, 0.406]
IMAGENET_STD = [0.229, 0.224, 0.225]
IGNORE = 255


def fail(msg):
    sys.exit(f"error: {msg}")


# ----------------------------------------------------------------------------------------------------------------
# The original's helpers.kmeans classes, restated (used unless --pixood-src gives the real ones). They are
# registered as the module `helpers.kmeans` so that torch.save pickles them under the original's class paths.
# ----------------------------------------------------------------------------------------------------------------
class OnlineKMeans:
    """helpers/kmeans.py OnlineKMeans: only what the PixOOD path uses (the container fit_nm_model fills, and
    the Euclidean distance knn_dist calls)."""

    def __init__(self, mahalanobis_dist=False, normalize_by_tau=False):
        self.MAX_NUM_CLUSTERS = 250
        self.normalize_by_tau = normalize_by_tau
        self.clusters = None        # [K, D]
        self.cluster_var = None     # [K]
        self.cluster_weight = None  # [K]
        self.exp_decay = 0.01
        self.intra_dist_factor = 3.0
        self.max_var = 30 ** 2
        self.min_var = 5 ** 2
        self.mahalanobis_dist = mahalanobis_dist

    def _dist_fnc(self, x, y, **kwargs):
        assert not self.mahalanobis_dist
        # rows of x in chunks of at most 1e6 / K (the same per-row values as one cdist call)
        max_rows = (1000.0 * 1000) / y.shape[0]
        splits = int(np.ceil(x.shape[0] / max_rows))
        parts = torch.chunk(x, splits, dim=0) if splits > 1 else [x]
        d = torch.cat([torch.cdist(p[None, ...], y[None, ...], p=2)[0, ...] for p in parts], dim=0)
        if getattr(self, "normalize_by_tau", False):
            d = d / self.cluster_var[None, :]
        return d


class DiffKMeansMultiClassv2(nn.Module):
    """helpers/kmeans.py DiffKMeansMultiClassv2 (condensation / soft k-means over whitened features)."""

    def __init__(self, num_classes, K_per_class, emb_size, _data=None, _labels=None, init_tau=20.0,
                 reset_assignment_thr=0.5, knn_type="condensation"):
        super().__init__()
        self.num_classes = num_classes
        self.K_per_class = K_per_class
        self.emb_size = emb_size
        self.knn_type = knn_type
        self.cluster_temp = nn.Parameter(0.5 * torch.ones(1), requires_grad=False)
        self.exp_distr_sigmoid_temp = 2
        self.exp_distr_sigmoid_max_value = 100
        assert 0 < init_tau < self.exp_distr_sigmoid_max_value
        t = init_tau / self.exp_distr_sigmoid_max_value
        # tau = sigmoid(p / 2) * 100 + 0.01 starts at init_tau: p = -2 log((1 - t) / t)
        self.exp_distr_temp = nn.Parameter(
            -self.exp_distr_sigmoid_temp * torch.log(torch.tensor((1 - t) / t)) * torch.ones(num_classes, K_per_class),
            requires_grad=True)
        self.reset_assignment_thr_ = reset_assignment_thr
        # per-channel whitening by the median and the (unbiased) std of the initialisation data
        self.register_buffer("norm_data_med", torch.median(_data, dim=0)[0], persistent=True)
        self.register_buffer("norm_data_std", torch.std(_data, dim=0), persistent=True)
        self._mu = None
        self.init_mu(self.norm_data(_data), _labels)
        self.decay_assign = 0.001
        self.class_t = torch.zeros(self.num_classes, dtype=torch.long)
        self.running_assignment = nn.Parameter(torch.ones(num_classes, K_per_class), requires_grad=False)
        self.running_batchsize = nn.Parameter(torch.ones(num_classes), requires_grad=False)
        self.hist_assignment = []
        self.training_loss = [[] for _ in range(self.num_classes)]

    def init_mu(self, data_mc, labels):
        mu = torch.zeros(self.num_classes, self.K_per_class, self.emb_size)
        for c in range(self.num_classes):
            mask = labels == c
            if mask.sum() == 0:
                mu[c, ...] = torch.rand(self.K_per_class, self.emb_size) - 0.5
                continue
            data = data_mc[mask, :]
            if data.shape[0] > self.K_per_class:
                idx = np.random.choice(np.arange(data.shape[0]), size=self.K_per_class, replace=False)
                noise = 0
            else:  # too few: with replacement, plus a little noise
                idx = np.random.choice(np.arange(data.shape[0]), size=self.K_per_class)
                noise = 0.1 * (torch.rand(self.K_per_class, self.emb_size) - 0.5)
            mu[c, ...] = data[idx, :] + noise
        self._mu = nn.Parameter(mu, requires_grad=True)
        self._mu_init = self._mu.detach().cpu()

    def sim_fnc(self, data):
        mu = self._mu.reshape(-1, self.emb_size)  # "c k d -> (c k) d"
        dist = -torch.cdist(data[None, ...], mu[None, ...], p=2)[0, ...]
        dist = dist * (100.0 / np.sqrt(data.shape[1]))  # whitened data: bring distances to a useful range
        self.not_valid_mask = torch.logical_not(self.mu_valid).reshape(-1)
        dist[:, self.not_valid_mask] = -1e12
        return dist.reshape(-1, self.num_classes, self.K_per_class)

    def compute_assignment(self, sim):
        return torch.nn.functional.softmax(self.cluster_temp * sim, dim=2)

    def update_stats(self, r, labels):
        for c in range(self.num_classes):
            mask = labels == c
            if mask.sum() == 0:
                continue
            count = r[mask, c, :].detach().sum(dim=0)
            self.class_t[c] = self.class_t[c] + 1
            qt = self.decay_assign / (1 - torch.pow(1 - self.decay_assign, self.class_t[c]))  # unbiased EWA
            self.running_assignment[c, :] = (1.0 - qt) * self.running_assignment[c, :] + qt * count
            self.running_batchsize[c] = (1.0 - qt) * self.running_batchsize[c] + qt * mask.sum().cpu().item()
        self.hist_assignment.append(self.running_assignment.detach().clone().cpu().numpy())

    def forward(self, data_dict):
        data = self.norm_data(data_dict.data)
        labels = data_dict.labels
        sim = self.sim_fnc(data)
        r = self.compute_assignment(sim)
        self.update_stats(r, labels)
        logpdf = self.eval_log_distribution(-sim)
        loss = 0
        for c in range(self.num_classes):
            mask = labels == c
            if mask.sum() == 0:
                continue
            if self.knn_type == "condensation":
                class_loss = -(logpdf[mask, c, :] * r[mask, c, :]).sum(dim=1).mean(dim=0)
            elif self.knn_type == "softkmeans":
                class_loss = ((-sim[mask, c, :]).pow(2) * r[mask, c, :]).sum(dim=1).mean(dim=0)
            else:
                raise NotImplementedError(self.knn_type)
            self.training_loss[c].append(class_loss.detach().cpu().item())
            loss = loss + class_loss
        return loss

    def reset_clusters(self, data_dict):
        with torch.no_grad():
            data = self.norm_data(data_dict.data)
            labels = data_dict.labels
            for c in range(self.num_classes):
                to_reset = torch.nonzero(self.running_assignment[c, :] < self.reset_assignment_thr[c]).flatten()
                to_reset = to_reset.cpu().numpy().tolist()
                valid = labels == c
                if len(to_reset) > 0 and valid.sum().item() > 0:
                    idx = np.random.choice(np.arange(valid.sum().item()), size=len(to_reset))
                    self._mu[c, to_reset, :] = (data[valid, :][idx, :] + (1e-6 / np.sqrt(self.emb_size))
                                                * torch.rand((len(to_reset), self.emb_size)))
                    self.running_assignment[c, to_reset] = 1.1 * self.reset_assignment_thr[c]

    def assignment(self, data):
        sim = self.sim_fnc(data).detach()
        return sim, self.compute_assignment(sim)

    @property
    def tau(self):
        return (torch.nn.functional.sigmoid(self.exp_distr_temp / self.exp_distr_sigmoid_temp)
                * self.exp_distr_sigmoid_max_value + 1. / self.exp_distr_sigmoid_max_value)

    def eval_log_distribution(self, dist):
        tau = self.tau
        return (-dist / tau[None, ...]) - tau[None, ...].log()

    @property
    def reset_assignment_thr(self):
        return (self.running_batchsize / self._mu.shape[1]) * self.reset_assignment_thr_

    @property
    def mu_valid(self):
        return self.running_assignment > self.reset_assignment_thr[:, None].tile(1, self.running_assignment.shape[1])

    @property
    def mu(self):
        return (self._mu * self.norm_data_std[None, :]) + self.norm_data_med[None, :]

    def norm_data(self, data):
        return (data - self.norm_data_med[None, :]) / self.norm_data_std[None, :]


def install_restated_kmeans():
    helpers = types.ModuleType("helpers")
    helpers.__path__ = []
    km = types.ModuleType("helpers.kmeans")
    for cls in (OnlineKMeans, DiffKMeansMultiClassv2):
        cls.__module__ = "helpers.kmeans"
        setattr(km, cls.__name__, cls)
    helpers.kmeans = km
    sys.modules["helpers"] = helpers
    sys.modules["helpers.kmeans"] = km
    return km


def import_original(src):
    code = os.path.join(src, "code")
    for f in ("helpers/kmeans.py", "helpers/neyman_pearson.py", "net/models/grood.py", "net/models/dinov2.py"):
        if not os.path.isfile(os.path.join(code, f)):
            fail(f"--pixood-src {src}: {os.path.join('code', f)} not found (expected a vojirt/PixOOD checkout)")
    sys.path.insert(0, code)
    import helpers.kmeans as km  # noqa: E402
    import helpers.neyman_pearson as npt  # noqa: E402
    return km, npt


# ----------------------------------------------------------------------------------------------------------------
# The N-P task (helpers/neyman_pearson.py), restated
# ----------------------------------------------------------------------------------------------------------------
def dist2sim(dists, slope=0.5):
    return 1.0 / (1.0 + dists * slope)


def estimate_np(labels, logits, nm_dist, num_classes, grid_n, ood_seed):
    """estimate_neyman_pearson_task with NumPy 1.x semantics; inputs as the original's numpy() gives them."""
    nm_sim = dist2sim(nm_dist)
    max_logit = float(np.max(logits))  # NumPy 1.x: float32 max, then -M - 5 in float64
    axes = np.meshgrid(np.linspace(-max_logit - 5, max_logit + 5, num=grid_n), np.linspace(0.0, 1, num=grid_n))
    grid = np.stack(axes, axis=-1).reshape(-1, 2)  # "r c d -> (r c) d": node (i, j) = (logit_j, sim_i)
    logit_q, sim_q = [], []
    for c in range(num_classes):
        mask = labels == c
        logit_q.append(np.quantile(logits[mask, c], 0.9))
        sim_q.append(np.quantile(nm_sim[mask, c], 0.9))
    np.random.seed(ood_seed)  # the original draws from the unseeded global state
    sim_data = np.stack([norm.rvs(loc=0, scale=np.mean(logit_q) / 4.0, size=10000),
                         norm.rvs(loc=0, scale=np.mean(sim_q) / 8.0, size=10000)], axis=1)
    s_cov = np.cov(sim_data.T)
    out = SimpleNamespace(class_means=[], class_covs=[], ood_estimate_means=[], ood_estimate_covs=[], ood_classes=[],
                          interp_fnc=[])
    tables = []
    for c in range(num_classes):
        mask = labels == c
        if np.sum(mask) == 0:
            raise RuntimeError(f"ERROR(N-P Task): No datapoints for class {c}!")
        space = np.stack([logits[mask, c], nm_sim[mask, c]], axis=1)
        out.class_means.append(np.mean(space, axis=0))
        out.class_covs.append(np.cov(space.T))
        out.ood_estimate_means.append(np.array([0, 0]))
        out.ood_estimate_covs.append(s_cov.copy())
        p_c = multivariate_normal.pdf(grid, mean=out.class_means[-1], cov=out.class_covs[-1], allow_singular=True)
        p_ood = multivariate_normal.pdf(grid, mean=out.ood_estimate_means[-1], cov=out.ood_estimate_covs[-1],
                                        allow_singular=True)
        with np.errstate(divide="ignore", invalid="ignore"):
            r = p_c / p_ood
        order = np.argsort(r)
        rs, ps = r[order], p_c[order]
        keep = rs[1:] != rs[:-1]  # a node whose r equals the previous one is skipped (NaN != NaN: kept)
        with np.errstate(invalid="ignore"):
            x_val = (0.5 * (rs[1:] + rs[:-1]))[keep]
        y_val = np.cumsum(ps[1:][keep]) / np.sum(p_c)  # running sum from the first kept node's own p
        out.interp_fnc.append(interp1d([0.0] + x_val.tolist() + [np.inf], [0] + y_val.tolist() + [1.0],
                                       kind="linear"))
        tables.append((x_val, y_val))
    return out, max_logit, tables


def eval_np(model, logits, nm_dist, num_classes):
    """eval_neyman_pearson_task restated: returns (the float32 array it returns, the float64 values)."""
    nm_sim = dist2sim(nm_dist)
    out32 = np.zeros_like(nm_sim)
    out64 = np.zeros(nm_sim.shape, np.float64)
    for c in range(num_classes):
        z = np.stack([logits[:, c], nm_sim[:, c]], axis=1)
        p1 = multivariate_normal.pdf(z, mean=model.class_means[c], cov=model.class_covs[c])
        p2 = multivariate_normal.pdf(z, mean=model.ood_estimate_means[c], cov=model.ood_estimate_covs[c])
        if not np.all(p2 > 0):
            raise RuntimeError("an evaluation point underflows the OOD density (r = inf/NaN): pick finite ones")
        r = p1 / p2
        out64[:, c] = model.interp_fnc[c](r)
        out32[:, c] = out64[:, c]
    return out32, out64


# ----------------------------------------------------------------------------------------------------------------
# The networks
# ----------------------------------------------------------------------------------------------------------------
def backbone_sizes(sd, path):
    try:
        D = sd["patch_embed.proj.weight"].shape[0]
        patch = sd["patch_embed.proj.weight"].shape[-1]
        depth = len({k.split(".")[1] for k in sd if k.startswith("blocks.")})
        mlp = sd["blocks.0.mlp.fc1.weight"].shape[0]
    except KeyError as e:
        fail(f"{path}: not a torch-hub DINOv2 state_dict (missing {e})")
    cfg = os.path.join(os.path.dirname(path), "config.json")
    if not os.path.isfile(cfg):
        fail(f"{path}: needs a config.json beside it naming num_attention_heads")
    with open(cfg) as f:
        heads = int(json.load(f)["num_attention_heads"])
    if any(k.startswith("register_tokens") for k in sd):
        fail(f"{path}: register tokens are not supported by the PyPI dinov2 code used here")
    return dict(D=D, patch=patch, depth=depth, mlp=mlp, heads=heads)


def build_dinov2(sd, sizes):
    from dinov2.models import vision_transformer as vits
    # torch-hub's _make_dinov2_model arguments (img_size 518, init_values 1, mlp ffn, block_chunks 0)
    m = vits.DinoVisionTransformer(img_size=518, patch_size=sizes["patch"], embed_dim=sizes["D"], depth=sizes["depth"],
                                   num_heads=sizes["heads"], mlp_ratio=sizes["mlp"] / sizes["D"],
                                   block_fn=partial(vits.Block, attn_class=vits.MemEffAttention), init_values=1.0,
                                   ffn_layer="mlp", block_chunks=0)
    m.load_state_dict(sd, strict=True)
    return m.eval()


class BackboneNet(nn.Module):
    """dinov2.py DINOv2NetMultiScaleBaseline: frozen DINOv2 taps + a 1x1-conv decoder."""

    def __init__(self, dinov2, blocks_ids, emb_size, num_classes, patch, feature_resize_factor=1):
        super().__init__()
        self.dinov2 = dinov2
        for p in self.dinov2.parameters():
            p.requires_grad = False
        self.blocks_ids = blocks_ids
        self.patch_sz = patch
        self.feature_resize_factor = feature_resize_factor
        n = len(blocks_ids)
        self.decoder = nn.Sequential(nn.Conv2d(n * emb_size, n * emb_size, kernel_size=1, stride=1), nn.GELU(),
                                     nn.Conv2d(n * emb_size, num_classes, kernel_size=1, stride=1))

    @torch.no_grad()
    def forward(self, x):
        taps = self.dinov2.get_intermediate_layers(x, n=self.blocks_ids, norm=True)  # list of [B, h*w, D]
        h = int(x.shape[2] / self.patch_sz)
        emb = torch.cat(taps, dim=-1)
        emb = emb.reshape(emb.shape[0], h, -1, emb.shape[-1]).permute(0, 3, 1, 2)  # "b (h w) c -> b c h w"
        emb = F.interpolate(emb, scale_factor=self.feature_resize_factor, mode="bilinear")
        logits_embshape = self.decoder(emb)
        return SimpleNamespace(emb=emb.permute(0, 2, 3, 1), logits_embshape=logits_embshape.permute(0, 2, 3, 1))


def to_tensor(img_u8):
    """torchvision ToTensor of an RGB image: [H, W, 3] uint8 -> [3, H, W] float in [0, 1]."""
    return torch.from_numpy(np.ascontiguousarray(img_u8)).permute(2, 0, 1).float().div(255)


def test_transform(x, patch, mean, std):
    """DINOv2Augmentation.test: ResizeLongestSideDivisible(eval_mode=True) then Normalize."""
    H, W = x.shape[-2:]
    s = int((max(H, W) // patch) * patch)  # eval mode: the label is the input's own longest side
    if H >= W:
        size = [s, int(patch * ((W / (H / float(s))) // patch))]
    else:
        size = [int(patch * ((H / (W / float(s))) // patch)), s]
    if [H, W] != size:  # torchvision's resize returns the input unchanged at its own size
        x = F.interpolate(x[None], size=size, mode="bilinear", align_corners=False, antialias=True)[0]
    m = torch.tensor(mean, dtype=torch.float32)[:, None, None]
    sd = torch.tensor(std, dtype=torch.float32)[:, None, None]
    return (x - m) / sd


def smooth_image(rng, H, W):
    """A random RGB uint8 image: bilinear-upsampled coarse noise (random cell size and contrast) plus fine noise
    of a random level, so that patches differ in texture as well as colour."""
    cells = int(rng.integers(2, 13))
    contrast = rng.uniform(0.2, 1.0)
    coarse = 0.5 + contrast * (rng.uniform(0, 1, size=(1, 3, cells, cells)) - 0.5)
    img = F.interpolate(torch.from_numpy(coarse.astype(np.float32)), size=(H, W), mode="bilinear",
                        align_corners=False)[0]
    img = img + torch.from_numpy(rng.normal(0, rng.uniform(0.01, 0.25), size=(3, H, W)).astype(np.float32))
    img = (img.clamp(0, 1) * 255).round().to(torch.uint8)
    return img.permute(1, 2, 0).numpy()  # [H, W, 3]


# ----------------------------------------------------------------------------------------------------------------
# fit_nm_model / compute_nm_model (grood.py), restated
# ----------------------------------------------------------------------------------------------------------------
def fit_nm_model(km, batches, num_classes, emb_size, max_K, lr, init_tau, knn_type, reinit, tau_norm, custom_data,
                 max_epochs=100):
    max_init = 10000
    order = np.random.permutation(len(batches))
    init = [torch.empty((0, emb_size)) for _ in range(num_classes)]
    for i in order:
        target, emb = batches[i]
        for ul in torch.unique(target).numpy().tolist():
            if ul == IGNORE or init[ul].shape[0] > max_init:
                continue
            init[ul] = torch.cat([init[ul], emb[target == ul, :]], dim=0)
        if all(init[c].shape[0] > max_init for c in range(num_classes)):
            break
    init_labels = torch.cat([torch.ones(init[c].shape[0], dtype=torch.long) * c for c in range(num_classes)])
    init_data = torch.cat(init, dim=0)
    model = km.DiffKMeansMultiClassv2(num_classes, max_K, emb_size, _data=init_data, _labels=init_labels,
                                      knn_type=knn_type, init_tau=init_tau)
    opt = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=0.0)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, max_epochs)

    def temperature(it, n, start, end):
        return start + 0.5 * (1.0 - np.cos(np.pi * it / n)) * (end - start)

    losses, iteration = [], 0
    for epoch in range(max_epochs):
        order = np.random.permutation(len(batches))
        model.cluster_temp = nn.Parameter(torch.tensor(temperature(epoch, max_epochs, 0.5, 2), dtype=torch.float32),
                                          requires_grad=False)
        total, count = 0.0, 0.0
        for i in order:
            target, emb = batches[i]
            opt.zero_grad()
            mask = target != IGNORE
            dd = SimpleNamespace(data=emb[mask, :], val_data=None, labels=target[mask], val_labels=None)
            loss = model.forward(dd)
            loss.backward()
            opt.step()
            total += loss.item()
            count += 1
            iteration += 1
            if reinit and (epoch >= 1 and iteration % int(0.5 * len(batches)) == 0 and epoch < 0.9 * max_epochs):
                model.reset_clusters(dd)
        sched.step()
        losses.append(total / count)

    counts = torch.zeros_like(model.mu_valid, dtype=torch.float32)
    for target, emb in batches:
        mask = target != IGNORE
        _, r = model.assignment(model.norm_data(emb[mask, :]))
        for c in range(num_classes):
            dm = target[mask] == c
            valid = model.mu_valid[c, :]
            a = torch.argmax(r[dm, c, :][:, valid], dim=-1)
            counts[c, valid] += torch.nn.functional.one_hot(a, num_classes=valid.sum().item()).float().sum(dim=0)
    with torch.no_grad():
        model.running_assignment[~(counts > 0)] = 0  # drop valid centres nothing is assigned to
    custom_data.setdefault("kmeans_mc_models", []).append(model)
    custom_data.setdefault("kmeans_mc_models_train_loss", []).append(losses)
    clusters = [km.OnlineKMeans(mahalanobis_dist=False, normalize_by_tau=tau_norm) for _ in range(num_classes)]
    for c in range(num_classes):
        valid = model.mu_valid[c, :].detach()
        clusters[c].clusters = model.mu[c, valid].detach()
        clusters[c].cluster_var = model.tau[c, valid].detach()
        clusters[c].cluster_weight = model.running_assignment[c, valid].detach()
    return clusters


def knn_dist_min(clusters, emb, c):
    k = clusters[c]
    return torch.min(k._dist_fnc(emb, k.clusters, cov=k.cluster_var), dim=-1)[0]


def cluster_stats(clusters, batches, num_classes):
    """nm_clusters_accuracy(full=True): mean cluster precision, class accuracy, prob. accuracy, log prob."""
    tp = [torch.zeros(k.clusters.shape[0]) for k in clusters]
    fp = [torch.zeros(k.clusters.shape[0]) for k in clusters]
    y_true, y_pred, y_prob, total = [], [], [], 0.0
    for target, emb in batches:
        dmin = torch.zeros(emb.shape[0], num_classes)
        did = torch.zeros(emb.shape[0], num_classes, dtype=torch.long)
        prob = torch.zeros(emb.shape[0], num_classes)
        for c, k in enumerate(clusters):
            d = k._dist_fnc(emb, k.clusters, cov=k.cluster_var)
            m = torch.min(d, dim=-1)
            dmin[:, c], did[:, c] = m[0], m[1]
            prob[:, c] = torch.max((1.0 / (k.cluster_var[None, :].sqrt() * np.sqrt(2.0 * np.pi)))
                                   * torch.exp(-0.5 * d.pow(2) / k.cluster_var[None, :]), dim=-1)[0]
        y_pred.extend(torch.argmin(dmin, dim=-1).numpy())
        y_prob.extend(torch.argmax(prob, dim=-1).numpy())
        y_true.extend(target.numpy())
        cls = torch.argmin(dmin, dim=-1)
        valid = target != IGNORE
        for i in torch.nonzero((target == cls) & valid).flatten():
            tp[target[i]][did[i, target[i]]] += 1
        for i in torch.nonzero((target != cls) & valid).flatten():
            fp[cls[i]][did[i, cls[i]]] += 1
        vi = torch.nonzero(valid).flatten()
        total += torch.log(prob[vi, target[vi].long()]).sum().item()
    y_true, y_pred, y_prob = map(np.array, (y_true, y_pred, y_prob))
    acc = [np.mean(y_pred[y_true == c] == c) for c in np.unique(y_true) if c != IGNORE]
    accp = [np.mean(y_prob[y_true == c] == c) for c in np.unique(y_true) if c != IGNORE]
    P = np.mean([torch.nanmean(tp[i] / (tp[i] + fp[i])).numpy() for i in range(len(tp))])
    return [P, np.mean(acc), np.mean(accp), total]


# ----------------------------------------------------------------------------------------------------------------
# files
# ----------------------------------------------------------------------------------------------------------------
def parameters_yaml(a, sizes, name):
    """A PixOOD experiment's parameters.yaml (cfg.dump(): sections and keys as in the released one)."""
    return {
        "DATASET": {"AUGMENT": "DINOv2Augmentation", "OOD_SELECTED_LABELS": None,
                    "SELECTED_LABELS": list(range(a.classes)), "TEST": "synthetic", "TRAIN": "synthetic",
                    "VAL": "synthetic"},
        "EXPERIMENT": {"EPOCHS": 1, "EVAL_INTERVAL": 1, "EVAL_METRIC": "SegmEvaluator", "NAME": name, "OUT_DIR": "./",
                       "RECOMPUTE_NM": True, "RESUME_CHECKPOINT": None, "SKIP_EPOCHS": True,
                       "USE_EVAL_METRIC_FOR_CHCK": True},
        "INPUT": {"BATCH_SIZE": 4, "IMG_SIZE": a.label, "IMG_TRAIN_COLOR_AUG": [0.2, 0.2, 0.2, 0.2],
                  "NORM_MEAN": IMAGENET_MEAN, "NORM_STD": IMAGENET_STD, "RANDOMCROP_AUG": False},
        "LOSS": {"IGNORE_LABEL": IGNORE, "TYPE": ["CrossEntropyLoss"], "WEIGHTS": [1.0]},
        "MODEL": {"BACKBONE_EXP_DIR": "./_out/experiments/backbone_lp/", "EMB_SIZE": sizes["D"],
                  "FEATURE_RESIZE_FACTOR": 1, "FILENAME": "grood", "FINETUNE": False, "INIT_TAU": 10,
                  "KNN_REINIT": True, "KNN_TYPE": "condensation", "MAHALANOBIS_DIST": False, "MAX_K": a.prototypes,
                  "MIXUP": False, "NET": "GROODNetKNMSoftMultiClass", "NUM_CLASSES": a.classes, "PATCH_SIZE": 14,
                  "PATCH_MAJORITY_VOTE_THR": 0.9, "PDF_DIST2NP": False, "RESET_ASSIGNMENT_THR": 1.0,
                  "TAU_NORM": False},
        "OPTIMIZER": {"CLIP_GRAD": -1.0, "LR": 0.1, "METHOD": "adamw", "MOMENTUM": 0.9, "NESTEROV": False,
                      "SCHEDULER": "none", "WEIGHT_DECAY": 0.0005},
        "SYSTEM": {"GPU_IDS": [0], "NUM_CPU": 4, "RNG_SEED": 42, "USE_GPU": False},
    }


def backbone_yaml(a, sizes, taps):
    """code/config/dinov2_vit_l.yaml, shaped like the original's (its sizes replaced by the tiny backbone's)."""
    return {
        "SYSTEM": {"RNG_SEED": 42},
        "MODEL": {"FILENAME": "dinov2", "NET": "DINOv2NetMultiScaleBaseline", "EMB_SIZE": sizes["D"],
                  "PATCH_SIZE": 14, "NUM_CLASSES": a.classes, "ARCH": a.arch, "MULTISCALE": taps,
                  "PATCH_MAJORITY_VOTE_THR": 0.9, "FEATURE_RESIZE_FACTOR": 1},
        "LOSS": {"TYPE": ["CrossEntropyLoss"], "WEIGHTS": [1.0]},
        "DATASET": {"TRAIN": "synthetic", "VAL": "synthetic", "TEST": "synthetic", "AUGMENT": "DINOv2Augmentation"},
        "INPUT": {"BATCH_SIZE": 4, "IMG_SIZE": a.label, "NORM_MEAN": IMAGENET_MEAN, "NORM_STD": IMAGENET_STD,
                  "IMG_TRAIN_COLOR_AUG": [0.2, 0.2, 0.2, 0.2], "RANDOMCROP_AUG": False},
        "EXPERIMENT": {"EPOCHS": 30, "SKIP_EPOCHS": False, "EVAL_INTERVAL": 1, "EVAL_METRIC": "SegmEvaluator",
                       "USE_EVAL_METRIC_FOR_CHCK": True, "NAME": "backbone_lp"},
        "OPTIMIZER": {"METHOD": "adamw", "LR": 0.0001, "SCHEDULER": "none"},
    }


def saver_state(model, epoch, optimizer, best_pred, custom_data):
    """Trainer.save_checkpoint + Saver.save_checkpoint(save_trainable_only=True): the dict torch.save writes."""
    sd = model.state_dict()
    state = {"epoch": epoch, "state_dict": sd, "optimizer": optimizer.state_dict(), "best_pred": best_pred,
             "custom_data": custom_data}
    trainable = {n: sd[n] for n, p in model.named_parameters() if p.requires_grad}
    trainable.update({n: sd[n] for n, _ in model.named_buffers()})
    state["state_dict"] = trainable
    state["save_trainable_only"] = True
    return state


class Expected:
    def __init__(self, folder):
        self.folder = folder
        self.files = {}
        os.makedirs(folder, exist_ok=True)

    def save(self, name, array, what):
        a = np.ascontiguousarray(array)
        np.save(os.path.join(self.folder, name), a)
        self.files[name] = {"dtype": str(a.dtype), "shape": list(a.shape), "what": what}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0], epilog="See the module docstring for details.",
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, help="experiment folder to create (must not exist, or use --force)")
    ap.add_argument("--expected", default=None, help="folder for the original's outputs (default OUT/expected)")
    ap.add_argument("--backbone", default="tests/fixtures/backbones/dinov2/original.pth",
                    help="torch-hub-layout DINOv2 state_dict with a config.json beside it")
    ap.add_argument("--pixood-src", default=None, help="checkout of vojirt/PixOOD: use its own classes/functions")
    ap.add_argument("--force", action="store_true", help="replace --out if it exists")
    ap.add_argument("--classes", type=int, default=2)
    ap.add_argument("--taps", default="1,2", help="MODEL.MULTISCALE (block ids, 0-based)")
    ap.add_argument("--label", type=int, default=112, help="INPUT.IMG_SIZE")
    ap.add_argument("--prototypes", type=int, default=16, help="MODEL.MAX_K")
    ap.add_argument("--train-images", type=int, default=40)
    ap.add_argument("--grid-n", type=int, default=2000, help="the N-P calibration grid (the original's 2000)")
    ap.add_argument("--arch", default="custom_dinov2_d64_depth3", help="MODEL.ARCH written to the backbone yaml")
    ap.add_argument("--seed", type=int, default=20250214)
    a = ap.parse_args()

    if a.classes < 2:
        fail("--classes must be >= 2 (the default eval classes are [0, 1])")
    if a.label % 14:
        fail(f"--label {a.label} must be a multiple of 14 (the original asserts it)")
    taps = [int(t) for t in a.taps.split(",")]
    expected_dir = a.expected or os.path.join(a.out, "expected")
    if os.path.exists(a.out):
        if not a.force:
            fail(f"{a.out} exists (use --force to replace it)")
        shutil.rmtree(a.out)
    if not os.path.isfile(a.backbone):
        fail(f"backbone {a.backbone} not found")

    if a.pixood_src:
        km, npt = import_original(a.pixood_src)
    else:
        km, npt = install_restated_kmeans(), None

    rng = np.random.default_rng(a.seed)
    torch.manual_seed(a.seed)
    np.random.seed(a.seed % (2 ** 31))

    sd = torch.load(a.backbone, map_location="cpu", weights_only=True)
    sizes = backbone_sizes(sd, a.backbone)
    D, patch = sizes["D"], sizes["patch"]
    if any(t < 0 or t >= sizes["depth"] for t in taps) or len(set(taps)) != len(taps):
        fail(f"--taps {taps}: must be distinct blocks of the {sizes['depth']}-block backbone")
    net = BackboneNet(build_dinov2(sd, sizes), taps, D, a.classes, patch)
    L = len(taps)
    with torch.no_grad():  # a decoder with a realistic logit spread (the default init gives |logit| < 1)
        net.decoder[2].weight.mul_(25.0)
    # the decoder's optimizer as the backbone_lp training leaves it (one AdamW step; before any output is taken)
    dec_opt = torch.optim.AdamW([p for p in net.parameters() if p.requires_grad], lr=1e-4, weight_decay=5e-4)
    net.decoder(torch.randn(1, L * D, 2, 2)).sum().backward()
    dec_opt.step()
    dec_opt.zero_grad()

    # training images and their patch features
    imgs = [smooth_image(rng, a.label, a.label) for _ in range(a.train_images)]
    xs = [test_transform(to_tensor(im), patch, IMAGENET_MEAN, IMAGENET_STD) for im in imgs]
    outs = [net(torch.stack(xs[i:i + 4])) for i in range(0, len(xs), 4)]  # INPUT.BATCH_SIZE 4
    with torch.no_grad():  # class balance: shift the last bias so the arg-max classes split evenly
        lg = torch.cat([o.logits_embshape.reshape(-1, a.classes) for o in outs])
        shift = lg.median(dim=0)[0]
        shift -= shift.mean()
        net.decoder[2].bias.sub_(shift)
    outs = [net(torch.stack(xs[i:i + 4])) for i in range(0, len(xs), 4)]

    def labels_of(o):
        t = torch.argmax(o.logits_embshape.reshape(-1, a.classes), dim=-1)
        drop = torch.from_numpy(rng.uniform(size=t.shape[0]) < 0.05)
        t[drop] = IGNORE
        return t

    batches = [(labels_of(o), o.emb[..., -D:].reshape(-1, D).contiguous()) for o in outs]

    # prototypes (compute_nm_model with NUM_KNN_TRIALS = 1)
    custom_data = {}
    clusters = fit_nm_model(km, batches, a.classes, D, a.prototypes, lr=0.1, init_tau=10, knn_type="condensation",
                            reinit=True, tau_norm=False, custom_data=custom_data)
    custom_data["knn_model"] = clusters
    stats = [cluster_stats(clusters, batches, a.classes)]
    custom_data["all_knn_models"] = [clusters]
    custom_data["all_knn_models_stats"] = np.array(stats)
    custom_data["knn_model"] = custom_data["all_knn_models"][int(np.argmax([s[1] for s in stats]))]

    # the N-P task on the training patches (train_n_p_task)
    labels = torch.cat([b[0] for b in batches]).numpy()
    logits = torch.cat([o.logits_embshape.reshape(-1, a.classes) for o in outs]).numpy()
    emb_all = torch.cat([b[1] for b in batches])
    nm_dist = torch.stack([knn_dist_min(clusters, emb_all, c) for c in range(a.classes)], dim=1).numpy()
    ood_seed = a.seed % 1000
    np_params, max_logit, tables = estimate_np(labels, logits, nm_dist, a.classes, a.grid_n, ood_seed)
    checks = {}
    if npt is not None:  # the real estimate_neyman_pearson_task on float64 copies == the restated one on the same
        np.Inf = np.inf
        l64, d64 = logits.astype(np.float64), nm_dist.astype(np.float64)
        np.random.seed(ood_seed)
        real = npt.estimate_neyman_pearson_task(torch.from_numpy(labels), torch.from_numpy(l64),
                                                torch.from_numpy(d64), a.classes, grid_num_samples=a.grid_n)
        mine, _, _ = estimate_np(labels, l64, d64, a.classes, a.grid_n, ood_seed)
        worst = 0
        for c in range(a.classes):
            for f in ("x", "y"):
                ra, ma = getattr(real.interp_fnc[c], f), getattr(mine.interp_fnc[c], f)
                if ra.shape != ma.shape or not np.array_equal(ra, ma, equal_nan=True):
                    fail(f"restated estimate_neyman_pearson_task differs from the original's (class {c}, {f})")
            worst = max(worst, float(np.max(np.abs(real.class_covs[c] - mine.class_covs[c]))))
        if worst != 0 or not np.array_equal(real.ood_estimate_covs[0], mine.ood_estimate_covs[0]):
            fail("restated estimate_neyman_pearson_task: Gaussians differ from the original's")
        checks["estimate_neyman_pearson_task"] = "restated == original (float64 inputs): tables bit-identical"
        print("  [ok] restated estimate_neyman_pearson_task == the original's (float64 inputs, bit-identical)")
    custom_data["n_p_model"] = np_params

    # write the experiment folder
    name = "pixood_synthetic"
    os.makedirs(os.path.join(a.out, "checkpoints"))
    os.makedirs(os.path.join(a.out, "code", "config"))
    with open(os.path.join(a.out, "parameters.yaml"), "w") as f:
        yaml.safe_dump(parameters_yaml(a, sizes, name), f, default_flow_style=False)
    with open(os.path.join(a.out, "code", "config", "dinov2_vit_l.yaml"), "w") as f:
        yaml.safe_dump(backbone_yaml(a, sizes, taps), f, default_flow_style=False, sort_keys=False)
    if a.pixood_src:  # Saver's rsync: the code's *.py files
        src = os.path.join(a.pixood_src, "code")
        for root, _, files in os.walk(src):
            for fn in files:
                if fn.endswith(".py"):
                    rel = os.path.relpath(os.path.join(root, fn), src)
                    os.makedirs(os.path.join(a.out, "code", os.path.dirname(rel)), exist_ok=True)
                    shutil.copyfile(os.path.join(root, fn), os.path.join(a.out, "code", rel))
    torch.save(saver_state(net, 30, dec_opt, 0.5, {}), os.path.join(a.out, "checkpoints", "checkpoint-backbone.pth"))

    class Grood(nn.Module):  # GROODNetKNMSoftMultiClass's module tree: self.model = the frozen backbone net
        def __init__(self, model):
            super().__init__()
            self.model = model
            for p in self.model.parameters():
                p.requires_grad = False

    grood = Grood(net)
    grood_opt = torch.optim.AdamW(grood.parameters(), lr=0.1, weight_decay=0.0005)
    torch.save(saver_state(grood, 1, grood_opt, 0.0, custom_data),
               os.path.join(a.out, "checkpoints", "checkpoint-latest.pth"))
    for p in net.decoder.parameters():
        p.requires_grad = False

    # ------------------------------------------------------------------------------------------------------------
    # the original's outputs
    # ------------------------------------------------------------------------------------------------------------
    ex = Expected(expected_dir)
    C = a.classes
    eval_fn = (lambda m, lgt, dst: npt.eval_neyman_pearson_task(m, torch.from_numpy(lgt), torch.from_numpy(dst), C)
               .numpy()) if npt is not None else None

    def np_set(tag, lgt, dst, what):
        s32, s64 = eval_np(np_params, lgt, dst, C)
        if eval_fn is not None:
            real = eval_fn(np_params, lgt, dst)
            if real.dtype != np.float32 or not np.array_equal(real, s32):
                fail(f"restated eval_neyman_pearson_task differs from the original's on set {tag}")
            checks[f"eval_neyman_pearson_task {tag}"] = "restated == original (bit-identical)"
        ex.save(f"np_{tag}_logits.npy", lgt.astype(np.float32), f"{what}: logits (eval input)")
        ex.save(f"np_{tag}_dists.npy", dst.astype(np.float32), f"{what}: nearest-prototype distances (eval input)")
        ex.save(f"np_{tag}_sims.npy", dist2sim(dst.astype(np.float32)), "dist2sim of the dists, float32")
        ex.save(f"np_{tag}_scores.npy", s64, "interp1d scores per class, float64 (before the float32 store)")
        ex.save(f"np_{tag}_scores_f32.npy", s32, "eval_neyman_pearson_task's float32 output")

    # held-out images: their patches
    held = [smooth_image(rng, a.label, a.label) for _ in range(4)]
    ho = net(torch.stack([test_transform(to_tensor(im), patch, IMAGENET_MEAN, IMAGENET_STD) for im in held]))
    ho_emb = ho.emb.reshape(-1, L * D)
    ho_logits = ho.logits_embshape.reshape(-1, C)
    ho_dist = torch.stack([knn_dist_min(clusters, ho_emb[:, -D:].contiguous(), c) for c in range(C)], dim=1)
    pick = rng.choice(ho_emb.shape[0], size=200, replace=False)
    np_set("clouds", ho_logits.numpy()[pick], ho_dist.numpy()[pick], "200 held-out patches")
    # uniform over the calibration grid and a margin beyond it (sims uniform in [0.02, 1])
    n_wide = 300
    lw = rng.uniform(-max_logit - 8, max_logit + 8, size=(n_wide, C)).astype(np.float32)
    sw = rng.uniform(0.02, 1.0, size=(n_wide, C))
    dw = ((1.0 / sw - 1.0) / 0.5).astype(np.float32)
    np_set("wide", lw, dw, "300 points uniform over logit [-M-8, M+8], sim [0.02, 1]")

    # LUT grid nodes: the score at (logit_j, sim_i), computed as eval_neyman_pearson_task does
    n_lut = 200
    la = np.linspace(-max_logit - 5, max_logit + 5, num=n_lut)
    sa = np.linspace(0.0, 1.0, num=n_lut)
    nodes = []
    for c in range(C):
        for i in (0, n_lut - 1):
            for j in (0, n_lut - 1):
                nodes.append((c, i, j))
        for k in range(0, n_lut, 7):
            nodes += [(c, 0, k), (c, n_lut - 1, k), (c, k, 0), (c, k, n_lut - 1)]
        for i, j in zip(rng.integers(0, n_lut, 1500), rng.integers(0, n_lut, 1500)):
            nodes.append((c, int(i), int(j)))
    nodes = np.array(sorted(set(nodes)), np.uint16)
    vals = np.zeros(nodes.shape[0])
    for c in range(C):
        sel = nodes[:, 0] == c
        z = np.stack([la[nodes[sel, 2]], sa[nodes[sel, 1]]], axis=1)
        p1 = multivariate_normal.pdf(z, mean=np_params.class_means[c], cov=np_params.class_covs[c])
        p2 = multivariate_normal.pdf(z, mean=np_params.ood_estimate_means[c], cov=np_params.ood_estimate_covs[c])
        if not np.all(p2 > 0):
            fail("a LUT node underflows the OOD density; the expected value there would not be the table's")
        vals[sel] = np_params.interp_fnc[c](p1 / p2)
    ex.save("lut_nodes.npy", nodes, "LUT nodes (class, sim node i, logit node j) of the 200 x 200 grid")
    ex.save("lut_values.npy", vals, "score at those nodes, float64 (interp1d on the full table)")

    # nearest-prototype distances (knn_dist_min) of fixed vectors: held-out features, prototypes + noise, random
    protos = torch.cat([k.clusters for k in clusters])
    fv = torch.cat([ho_emb[torch.from_numpy(pick[:32]), -D:],
                    protos[torch.from_numpy(rng.integers(0, protos.shape[0], 16))]
                    + 0.3 * torch.from_numpy(rng.normal(size=(16, D)).astype(np.float32)),
                    torch.from_numpy(rng.normal(0, 1.5, size=(16, D)).astype(np.float32))]).contiguous()
    pd32 = torch.stack([knn_dist_min(clusters, fv, c) for c in range(C)], dim=1)
    f64 = fv.double()
    pd64 = torch.stack([torch.sqrt(((f64[:, None, :] - k.clusters.double()[None]) ** 2).sum(-1)).min(dim=1)[0]
                        for k in clusters], dim=1)
    ex.save("proto_features.npy", fv.numpy(), "feature vectors [N, D]: 32 held-out, 16 prototype + noise, 16 random")
    ex.save("proto_dists.npy", pd32.numpy(), "knn_dist_min per class (torch.cdist, float32)")
    ex.save("proto_dists_f64.npy", pd64.numpy(), "the same distances in float64")

    # the decoder on fixed tap features
    dfeat = ho_emb[torch.from_numpy(pick[:48])].contiguous()
    with torch.no_grad():
        dlog = net.decoder(dfeat.T.reshape(1, L * D, -1, 1))[0, :, :, 0].T.contiguous()
    ex.save("decoder_features.npy", dfeat.numpy(), "concatenated tap features [N, L*D] (held-out patches)")
    ex.save("decoder_logits.npy", dlog.numpy(), "the decoder's logits (1x1 convs, float32)")

    # end to end: pixood.py PixOOD.evaluate(pil_image) with eval_labels [0, 1], eval_scale_factor 1
    eval_labels = [0, 1]
    e2e = []
    for k, (H, W) in enumerate([(80, 120), (112, 84)]):
        im = smooth_image(rng, H, W)
        x = test_transform(to_tensor(im), patch, IMAGENET_MEAN, IMAGENET_STD)[None]
        out = net(x)
        h, w = out.emb.shape[1], out.emb.shape[2]
        emb = out.emb[..., -D:].reshape(-1, D).contiguous()
        lgt = out.logits_embshape.reshape(-1, C)
        dst = torch.stack([knn_dist_min(clusters, emb, c) for c in range(C)], dim=1)
        if eval_fn is not None:
            score = eval_fn(np_params, lgt.numpy(), dst.numpy())
        else:
            score = eval_np(np_params, lgt.numpy(), dst.numpy(), C)[0]
        score_all = torch.from_numpy(score).reshape(1, h, w, C)
        hi = F.interpolate(score_all.permute(0, 3, 1, 2), size=[H, W], mode="bilinear").permute(0, 2, 3, 1)[0]
        anomaly = 1.0 - torch.max(hi[..., eval_labels], dim=-1)[0]
        ex.save(f"e2e_{k}_image.npy", np.ascontiguousarray(im.transpose(2, 0, 1)), f"input image [3, {H}, {W}] uint8")
        ex.save(f"e2e_{k}_anomaly.npy", anomaly.numpy(), "PixOOD.evaluate: 1 - max over eval_labels [0, 1]")
        ex.save(f"e2e_{k}_scores.npy", score_all[0].numpy(), f"patch-level scores [{h}, {w}, C]")
        e2e.append({"height": H, "width": W, "grid": [h, w], "input": list(x.shape[-2:])})

    expected = {
        "made_by": "scripts/make_original_experiment.py",
        "original": f"github.com/vojirt/PixOOD @ {ORIGINAL_COMMIT}"
                    + (" (its own classes and eval function)" if npt is not None else " (restated)"),
        "versions": {"torch": torch.__version__.split("+")[0], "numpy": np.__version__, "scipy": scipy.__version__,
                     "pyyaml": yaml.__version__, "python": sys.version.split()[0]},
        "seed": a.seed,
        "backbone": os.path.basename(a.backbone),
        "backbone_sizes": sizes,
        "taps": sorted(taps),
        "label": a.label,
        "rounding": "original",
        "mean": IMAGENET_MEAN,
        "std": IMAGENET_STD,
        "classes": [f"class_{c}" for c in range(C)],
        "eval_classes": eval_labels,
        "decoder": [{"weight": [L * D, L * D], "activation": "gelu"}, {"weight": [C, L * D], "activation": "none"}],
        "prototype_counts": [int(k.clusters.shape[0]) for k in clusters],
        "prototype_slots": a.prototypes,
        "max_logit": max_logit,
        "grid_n": a.grid_n,
        "full_table_points": [int(t[0].shape[0]) for t in tables],
        "train_patches": int(labels.shape[0]),
        "train_patches_per_class": [int(np.sum(labels == c)) for c in range(C)],
        "e2e": e2e,
        "checks": checks,
        "files": ex.files,
    }
    with open(os.path.join(expected_dir, "expected.json"), "w") as f:
        json.dump(expected, f, indent=1)
        f.write("\n")
    print(f"experiment: {a.out}  (M = {max_logit!r}, prototypes {expected['prototype_counts']}, "
          f"full tables {expected['full_table_points']} points)")
    print(f"expected outputs: {expected_dir} ({len(ex.files)} arrays)")


if __name__ == "__main__":
    main()
