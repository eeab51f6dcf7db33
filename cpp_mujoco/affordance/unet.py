"""A compact task-conditioned U-Net for affordance maps (docs/design.md "Affordance map").

One model serves all five tasks: a learned task embedding (one row per entry of
:data:`cpp_mujoco.affordance.TASKS`, i.e. one per prompt) modulates every block by FiLM
(``h * (1 + gamma) + beta``, gamma and beta linear in the embedding, zero-initialised so training
starts from the unconditioned net).

Input: RGB ``(B, 3, H, W)`` float in [0, 1] (H, W divisible by ``2 ** len(widths)``) and task
indices ``(B,)`` long. Output: ``(B, H, W)`` in [0, 1] (sigmoid); :meth:`AffordanceUNet.logits`
gives the pre-sigmoid map for a BCE loss.

Architecture (default ``widths=(16, 24, 32, 48)``), sized for the env loop on a CPU: a 4x4
stride-2 stem to H/2 x W/2 (the labels are Gaussian-blurred, so half resolution loses little),
then a U-Net over H/2 .. H/16: per encoder level two 3x3 convs with SiLU and FiLM after the second,
2x2 max-pool down; per decoder level nearest-neighbour up, concat skip, one 3x3 conv + FiLM + SiLU;
a 1x1 head and bilinear upsampling back to H x W. With ``full_res`` a residual refinement at
H x W (one 3x3 conv on the RGB, two 3x3 convs over [those features, upsampled logits], the last
zero-initialised) sharpens thin, far targets. No normalisation layers, so batch 1 and batch B
give the same numbers. About 113k parameters (~0.45 MB float32).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch
from torch import nn
from torch.nn import functional as F


@dataclass
class UNetConfig:
    widths: tuple[int, ...] = (16, 24, 32, 48)
    """Channels per U-Net level, from H/2 (the stem's output) down to H / 2^len(widths)."""
    n_tasks: int = 5
    """Rows of the task embedding, one per entry of `cpp_mujoco.affordance.TASKS`."""
    embed_dim: int = 16
    """Size of the task embedding that FiLM-modulates every block."""
    full_res: bool = False
    """Add the full-resolution refinement head (module docstring)."""
    fine_width: int = 8
    """Channels of the full-resolution refinement convs (with `full_res`)."""


class _Block(nn.Module):
    """[conv3x3 - SiLU -] conv3x3 - FiLM - SiLU."""

    def __init__(self, cin: int, cout: int, embed_dim: int, double: bool = True):
        super().__init__()
        self.c1 = nn.Conv2d(cin, cout, 3, padding=1) if double else None
        self.c2 = nn.Conv2d(cout if double else cin, cout, 3, padding=1)
        self.film = nn.Linear(embed_dim, 2 * cout)
        nn.init.zeros_(self.film.weight)
        nn.init.zeros_(self.film.bias)

    def forward(self, x: torch.Tensor, e: torch.Tensor) -> torch.Tensor:
        h = F.silu(self.c1(x)) if self.c1 is not None else x
        h = self.c2(h)
        gamma, beta = self.film(e)[:, :, None, None].chunk(2, dim=1)
        return F.silu(h * (1 + gamma) + beta)


class AffordanceUNet(nn.Module):
    def __init__(self, config: UNetConfig | None = None):
        super().__init__()
        self.config = cfg = config or UNetConfig()
        w = cfg.widths
        self.embed = nn.Embedding(cfg.n_tasks, cfg.embed_dim)
        self.stem = nn.Conv2d(3, w[0], 4, stride=2, padding=1)
        self.down = nn.ModuleList()
        cin = w[0]
        for c in w:
            self.down.append(_Block(cin, c, cfg.embed_dim))
            cin = c
        self.up = nn.ModuleList()
        for i in range(len(w) - 2, -1, -1):
            self.up.append(_Block(w[i + 1] + w[i], w[i], cfg.embed_dim, double=False))
        self.head = nn.Conv2d(w[0], 1, 1)
        nn.init.constant_(self.head.bias, -4.0)  # most pixels are background: start near 0.02
        if cfg.full_res:
            fw = cfg.fine_width
            self.fine = nn.Conv2d(3, fw, 3, padding=1)
            self.refine1 = nn.Conv2d(fw + 1, fw, 3, padding=1)
            self.refine2 = nn.Conv2d(fw, 1, 3, padding=1)
            nn.init.zeros_(self.refine2.weight)   # starts as the plain upsampled map
            nn.init.zeros_(self.refine2.bias)

    def logits(self, x: torch.Tensor, task: torch.Tensor) -> torch.Tensor:
        """Pre-sigmoid map ``(B, H, W)`` for RGB ``x`` (B, 3, H, W) in [0, 1] and ``task`` (B,)."""
        e = self.embed(task)
        size = x.shape[-2:]
        h = F.silu(self.stem(x * 2.0 - 1.0))
        skips = []
        for i, blk in enumerate(self.down):
            if i:
                h = F.max_pool2d(h, 2)
            h = blk(h, e)
            skips.append(h)
        skips.pop()
        for blk in self.up:
            h = F.interpolate(h, scale_factor=2, mode="nearest")
            h = blk(torch.cat([h, skips.pop()], dim=1), e)
        out = F.interpolate(self.head(h), size=size, mode="bilinear", align_corners=False)
        if self.config.full_res:
            f = F.silu(self.fine(x * 2.0 - 1.0))
            out = out + self.refine2(F.silu(self.refine1(torch.cat([f, out], dim=1))))
        return out[:, 0]

    def forward(self, x: torch.Tensor, task: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.logits(x, task))


def grow_full_res(model: AffordanceUNet) -> AffordanceUNet:
    """A copy of ``model`` with the full-resolution refinement head added; it computes the same
    maps until trained (the head's last conv starts at zero)."""
    if model.config.full_res:
        return model
    cfg = dataclasses.replace(model.config, full_res=True)
    grown = AffordanceUNet(cfg)
    missing, unexpected = grown.load_state_dict(model.state_dict(), strict=False)
    assert not unexpected and all(k.startswith(("fine", "refine")) for k in missing)
    return grown


def n_params(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


def to_input(rgb, device="cpu") -> torch.Tensor:
    """uint8 ``(B, H, W, 3)`` (numpy or tensor) -> float ``(B, 3, H, W)`` in [0, 1]."""
    t = torch.as_tensor(rgb, device=device)
    if t.ndim == 3:
        t = t[None]
    return t.permute(0, 3, 1, 2).float().div_(255.0)
