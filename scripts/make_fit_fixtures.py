"""Reference values for the fit's objectives, computed by PyTorch autograd.

Writes tests/fixtures/fit/reference.json: inputs, losses and gradients of
  * the condensation and soft k-means objectives of one class (the original's DiffKMeansMultiClassv2.forward
    restated: cdist distances scaled by 100/sqrt(D), responsibilities softmax(T * -dist) not detached,
    tau = sigmoid(theta / 2) * 100 + 0.01, an invalid centre masked with -1e12 as sim_fnc does), and
  * the decoder loss: 1x1-conv MLP (Linear, exact GELU, Linear) on a patch grid, logits upsampled with
    F.interpolate(mode="bilinear", align_corners=False) to the label size, nn.CrossEntropyLoss(ignore_index=255)
    over a batch of two frames of different sizes.
Used by tests/unit/fit_reference_test.cpp. Run: python scripts/make_fit_fixtures.py --out tests/fixtures/fit
"""
import argparse
import json
import os

import sys
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from script_deps import require  # noqa: E402
require(os.path.basename(__file__), "torch>=1.13")

import torch


def cluster_case(knn_type, gen):
    n, dim, k = 7, 4, 3
    x = torch.randn(n, dim, generator=gen, dtype=torch.float64) * 0.03
    mu = (torch.randn(k, dim, generator=gen, dtype=torch.float64) * 0.03).requires_grad_(True)
    theta = torch.tensor([-4.0, -1.0, -2.5], dtype=torch.float64, requires_grad=True)
    valid = torch.tensor([True, False, True])
    temperature = 1.3
    dist = torch.cdist(x[None], mu[None], p=2)[0] * (100.0 / dim ** 0.5)
    sim = -dist
    sim = torch.where(valid[None, :], sim, torch.full_like(sim, -1e12))
    r = torch.softmax(temperature * sim, dim=1)
    tau = torch.sigmoid(theta / 2) * 100 + 0.01
    if knn_type == "condensation":
        logpdf = -(-sim) / tau[None] - tau[None].log()
        loss = -(logpdf * r).sum(1).mean(0)
    else:
        loss = ((-sim) ** 2 * r).sum(1).mean(0)
    loss.backward()
    g_theta = theta.grad if theta.grad is not None else torch.zeros_like(theta)
    return {
        "type": knn_type, "n": n, "dim": dim, "k": k, "temperature": temperature,
        "x": x.flatten().tolist(), "mu": mu.detach().flatten().tolist(), "theta": theta.detach().tolist(),
        "valid": valid.int().tolist(), "loss": loss.item(), "grad_mu": mu.grad.flatten().tolist(),
        "grad_theta": g_theta.tolist(),
    }


def decoder_case(gen):
    fin, hidden, classes = 4, 5, 3
    w1 = torch.randn(hidden, fin, generator=gen, dtype=torch.float64, requires_grad=True)
    b1 = torch.randn(hidden, generator=gen, dtype=torch.float64, requires_grad=True)
    w2 = torch.randn(classes, hidden, generator=gen, dtype=torch.float64, requires_grad=True)
    b2 = torch.randn(classes, generator=gen, dtype=torch.float64, requires_grad=True)
    frames = []
    total_logits, total_labels = [], []
    for gh, gw, lh, lw in [(2, 3, 5, 8), (3, 2, 9, 7)]:
        feats = torch.randn(gh, gw, fin, generator=gen, dtype=torch.float64)
        labels = torch.randint(0, classes, (lh, lw), generator=gen)
        labels[torch.rand(lh, lw, generator=gen) < 0.25] = 255
        h = torch.nn.functional.gelu(feats @ w1.T + b1)
        z = (h @ w2.T + b2).permute(2, 0, 1)[None]
        up = torch.nn.functional.interpolate(z, size=(lh, lw), mode="bilinear", align_corners=False)
        total_logits.append(up[0].permute(1, 2, 0).reshape(-1, classes))
        total_labels.append(labels.reshape(-1))
        frames.append({"grid": [gh, gw], "size": [lh, lw], "features": feats.flatten().tolist(),
                       "labels": labels.flatten().tolist()})
    loss = torch.nn.CrossEntropyLoss(ignore_index=255)(torch.cat(total_logits), torch.cat(total_labels))
    loss.backward()
    return {
        "in": fin, "hidden": hidden, "classes": classes, "frames": frames,
        "w1": w1.detach().flatten().tolist(), "b1": b1.detach().tolist(),
        "w2": w2.detach().flatten().tolist(), "b2": b2.detach().tolist(), "loss": loss.item(),
        "grad_w1": w1.grad.flatten().tolist(), "grad_b1": b1.grad.tolist(),
        "grad_w2": w2.grad.flatten().tolist(), "grad_b2": b2.grad.tolist(),
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="tests/fixtures/fit")
    args = ap.parse_args()
    gen = torch.Generator().manual_seed(1234)
    doc = {
        "torch": torch.__version__,
        "cluster": [cluster_case("condensation", gen), cluster_case("softkmeans", gen)],
        "decoder": decoder_case(gen),
    }
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "reference.json"), "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()
