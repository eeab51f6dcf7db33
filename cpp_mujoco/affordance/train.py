"""Offline training of the affordance U-Net on collected (frame, label) data (docs/design.md "Affordance map").

Loss: binary cross-entropy of the sigmoid map against the soft simulator labels (per pixel), with
target pixels (label > ``pos_threshold``) weighted ``pos_weight`` times so that small, far targets
are not drowned by the background. Optionally (``peak_weight`` > 0) a *peak term* adds, per frame
with target pixels, the cross-entropy between the softmax of the logits over the pixels and the
label normalised to sum 1: it rewards putting the map's maximum on the target, with the same weight
for a 3-pixel far target as for a near one filling the view (the BCE's weight grows with the
target's area). Augmentation: horizontal flips (image and label together).
Adam with cosine learning-rate decay. CPU-trainable in minutes on ~15k frames.

Checkpoint (``torch.save`` of a plain dict, loadable with ``weights_only=True``)::

    {"format": "cpp_mujoco.affordance.unet/1", "config": UNetConfig.to_dict(),
     "tasks": list(TASKS), "state_dict": ..., "train": {arguments, per-epoch losses, seconds}}
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional as F

from cpp_mujoco.affordance import TASKS
from cpp_mujoco.affordance.unet import AffordanceUNet, UNetConfig, n_params
from cpp_mujoco.core.config import from_dict, to_dict

FORMAT = "cpp_mujoco.affordance.unet/1"


def loss_fn(logits: torch.Tensor, labels: torch.Tensor, pos_weight: float = 4.0,
            pos_threshold: float = 0.1, peak_weight: float = 0.0) -> torch.Tensor:
    w = 1.0 + (pos_weight - 1.0) * (labels > pos_threshold).float()
    loss = F.binary_cross_entropy_with_logits(logits, labels, weight=w)
    if peak_weight > 0:
        loss = loss + peak_weight * peak_loss(logits, labels, pos_threshold)
    return loss


def peak_loss(logits: torch.Tensor, labels: torch.Tensor, pos_threshold: float = 0.1) -> torch.Tensor:
    """Mean over frames with a target pixel (label > ``pos_threshold``) of the cross-entropy
    ``-sum q log softmax(logits)`` over the H*W pixels, ``q`` = the label (zeroed below the
    threshold) normalised to sum 1; 0 when no frame has a target pixel."""
    b = logits.shape[0]
    q = torch.where(labels > pos_threshold, labels, torch.zeros_like(labels)).reshape(b, -1)
    has = q.sum(1) > 0
    if not has.any():
        return logits.sum() * 0.0
    q = q[has] / q[has].sum(1, keepdim=True)
    logp = F.log_softmax(logits.reshape(b, -1)[has], dim=1)
    return -(q * logp).sum(1).mean()


def train(data: dict[str, np.ndarray], *, epochs: int = 6, batch_size: int = 64, lr: float = 3e-3,
          weight_decay: float = 1e-5, pos_weight: float = 4.0, peak_weight: float = 0.0,
          seed: int = 0, threads: int = 1,
          config: UNetConfig | None = None, init: AffordanceUNet | None = None,
          verbose: bool = True) -> tuple[AffordanceUNet, dict]:
    """Train a U-Net on ``data`` (arrays from :func:`cpp_mujoco.affordance.dataset.load`).

    ``init``: start from this model (fine-tuning) instead of a fresh one built from ``config``.
    Returns ``(model, info)`` with ``info`` holding the arguments and per-epoch mean losses.
    """
    torch.set_num_threads(threads)
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    model = init if init is not None else AffordanceUNet(config or UNetConfig(n_tasks=len(TASKS)))
    frames = torch.from_numpy(data["frames"])  # uint8 (N, H, W, 3)
    labels = torch.from_numpy(data["labels"].astype(np.float32))
    tasks = torch.from_numpy(data["task"].astype(np.int64))
    n = len(frames)
    steps_per_epoch = math.ceil(n / batch_size)
    total = epochs * steps_per_epoch
    opt = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=weight_decay)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda k: 0.5 * (1 + math.cos(math.pi * min(k, total) / total)) * min(1.0, (k + 1) / 50))
    history = []
    t0 = time.time()
    model.train()
    for ep in range(epochs):
        perm = torch.from_numpy(rng.permutation(n))
        losses = []
        for k in range(steps_per_epoch):
            idx = perm[k * batch_size:(k + 1) * batch_size]
            x = frames[idx].permute(0, 3, 1, 2).float().div_(255.0)
            y = labels[idx]
            flip = torch.from_numpy(rng.random(len(idx)) < 0.5)
            x[flip] = x[flip].flip(-1)
            y[flip] = y[flip].flip(-1)
            loss = loss_fn(model.logits(x, tasks[idx]), y, pos_weight=pos_weight, peak_weight=peak_weight)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
            losses.append(loss.item())
        history.append(float(np.mean(losses)))
        if verbose:
            print(f"epoch {ep + 1}/{epochs}: loss {history[-1]:.5f} ({time.time() - t0:.0f}s)", flush=True)
    model.eval()
    info = {"epochs": epochs, "batch_size": batch_size, "lr": lr, "weight_decay": weight_decay,
            "pos_weight": pos_weight, "peak_weight": peak_weight, "seed": seed, "frames": int(n), "loss": history,
            "seconds": round(time.time() - t0, 1), "params": n_params(model)}
    return model, info


def save_checkpoint(model: AffordanceUNet, path: str | Path, info: dict | None = None) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ckpt = {"format": FORMAT, "config": to_dict(model.config), "tasks": list(TASKS),
            "state_dict": {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()},
            "train": info or {}}
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(ckpt, tmp)
    tmp.replace(path)
    return path


def load_checkpoint(path_or_file) -> tuple[AffordanceUNet, dict]:
    """``(model in eval mode, checkpoint dict)`` from a path or an open binary file."""
    ckpt = torch.load(path_or_file, map_location="cpu", weights_only=True)
    if ckpt.get("format") != FORMAT:
        raise ValueError(f"not an affordance U-Net checkpoint (format {ckpt.get('format')!r})")
    if tuple(ckpt["tasks"]) != TASKS:
        raise ValueError(f"checkpoint task order {ckpt['tasks']} differs from {list(TASKS)}")
    model = AffordanceUNet(from_dict(UNetConfig, ckpt["config"]))
    model.load_state_dict(ckpt["state_dict"])
    model.eval()
    return model, ckpt
