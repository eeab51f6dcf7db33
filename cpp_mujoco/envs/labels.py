"""Simulator affordance labels: from a target segmentation and a depth map to a map in [0, 1].

MineCLIP does not exist for MuJoCo, so the U-Net's training labels come from the simulator
(docs/design.md "Affordance map"). Two styles, chosen by name (``cpp-mujoco affordance collect --label-style``):

- ``"reach"`` (the default, what the shipped ``unet.pt`` learned): each target pixel weighted by
  its closeness, 1 within reach and ``exp(-(d - reach) / decay)`` beyond, Gaussian-blurred by one
  pixel at 64x64. A target's mass shrinks with its apparent area *and* its closeness, so a trunk
  20 m away scores ~0 (benchmarks/results/exploration.md).
- ``"zoom"``: LS-Imagine's virtual zoom-in done with the simulator instead of MineCLIP. A window of
  side ``window`` (a fraction of the frame; 0.15 as LS-Imagine's sliding windows) zoomed to the full frame magnifies by ``1 / window``,
  so a target at depth ``d`` inside it looks as it would at ``d * window``. A window's relevance is
  the best zoomed closeness of the target pixels it holds; a pixel's label is the mean relevance of
  the windows (stride 1) that contain it, as LS-Imagine averages its sliding windows' MineCLIP
  scores. The label is at least the ``reach`` label, so near targets keep their pixel-level shape.
  A visible target now lights a window-sized blob up to the fog distance, and the blob grows as the
  target does, so the score rises along the whole approach (docs/affordance.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter, maximum_filter, uniform_filter

LABEL_DECAY = 10.0  # m: closeness falls to 1/e this far beyond reach


@dataclass(frozen=True)
class LabelStyle:
    """``window == 0``: per-pixel closeness (``reach``); ``window > 0``: virtual zoom-in windows of
    that side fraction (``zoom``). ``decay`` in metres beyond reach."""

    decay: float = LABEL_DECAY
    window: float = 0.0

    def __post_init__(self):
        if self.decay <= 0:
            raise ValueError(f"decay must be > 0 m, got {self.decay}")
        if not 0.0 <= self.window < 1.0:
            raise ValueError(f"window must be in [0, 1) of the frame, got {self.window}")


LABEL_STYLES: dict[str, LabelStyle] = {"reach": LabelStyle(), "zoom": LabelStyle(window=0.15)}


def label_style(name: str) -> LabelStyle:
    """The :class:`LabelStyle` called ``name``; an unknown name lists the valid ones."""
    try:
        return LABEL_STYLES[name]
    except KeyError:
        raise ValueError(f"unknown affordance label style {name!r}; valid: {', '.join(LABEL_STYLES)}") from None


def closeness(depth: np.ndarray, reach: float, decay: float) -> np.ndarray:
    """1 within ``reach``, ``exp(-(d - reach) / decay)`` beyond."""
    return np.where(depth <= reach, 1.0, np.exp(-(depth - reach) / decay))


def affordance_label(is_target: np.ndarray, depth: np.ndarray, reach: float,
                     style: LabelStyle = LABEL_STYLES["reach"]) -> np.ndarray:
    """(H, W) float32 label in [0, 1] from a boolean target mask and a depth map (metres)."""
    if is_target.shape != depth.shape or is_target.ndim != 2:
        raise ValueError(f"is_target {is_target.shape} and depth {depth.shape} must be the same (H, W)")
    h, w = is_target.shape
    pixel = gaussian_filter(is_target * closeness(depth, reach, style.decay), sigma=w / 64.0,
                            mode="constant")
    if style.window > 0:
        size = (max(1, round(style.window * h)), max(1, round(style.window * w)))
        zoomed = is_target * closeness(depth * style.window, reach, style.decay)
        relevance = maximum_filter(zoomed, size=size, mode="constant")   # per window centre
        pixel = np.maximum(pixel, uniform_filter(relevance, size=size, mode="constant"))
    return np.clip(pixel, 0.0, 1.0).astype(np.float32)
