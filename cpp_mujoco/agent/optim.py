"""Adam with global-norm gradient clipping, one per trained module."""

from __future__ import annotations

from typing import Iterable

import torch
from torch import nn

from .config import OptimConfig


class Optimizer:
    """Adam over `params` at cfg.lr; the subset `scaled` at cfg.lr * lr_scale (one parameter group
    when lr_scale is 1, so the state dict has the same layout as without it)."""

    def __init__(self, params: Iterable[nn.Parameter], cfg: OptimConfig,
                 scaled: Iterable[nn.Parameter] = (), lr_scale: float = 1.0):
        if not lr_scale > 0:
            raise ValueError(f"lr_scale must be > 0, got {lr_scale}")
        self.params = [p for p in params if p.requires_grad]
        self.cfg = cfg
        fast = {id(p) for p in scaled}
        groups = [{"params": self.params}]
        if lr_scale != 1.0 and fast:
            groups = [{"params": [p for p in self.params if id(p) not in fast]},
                      {"params": [p for p in self.params if id(p) in fast], "lr": cfg.lr * lr_scale}]
        self.opt = torch.optim.Adam(groups, lr=cfg.lr, eps=cfg.eps)
        self.lrs = [g["lr"] for g in self.opt.param_groups]

    def step(self, loss: torch.Tensor) -> torch.Tensor:
        """Backpropagate `loss`, clip the global gradient norm to cfg.clip, apply Adam.
        Returns the gradient norm before clipping."""
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        norm = nn.utils.clip_grad_norm_(self.params, self.cfg.clip)
        self.opt.step()
        return norm

    def state_dict(self) -> dict:
        return self.opt.state_dict()

    def load_state_dict(self, state: dict) -> None:
        """Adam's moments and step counts from `state`; lr and eps stay this optimiser's config
        (torch would restore the saved ones, and a warm start may have changed them)."""
        self.opt.load_state_dict(state)
        for group, lr in zip(self.opt.param_groups, self.lrs):
            group["lr"], group["eps"] = lr, self.cfg.eps
