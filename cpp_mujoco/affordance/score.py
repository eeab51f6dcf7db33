"""Affordance score, intrinsic reward (gated or potential-based), concentration and the virtual zoom-in
(docs/design.md "Affordance score and intrinsic reward").

Pure numpy; every function takes a map ``M`` of shape ``(H, W)`` (or ``(..., H, W)`` where
stated) with values in [0, 1]. Conventions (also in docs/affordance.md):

- Pixel ``(r, c)`` has its centre at ``(r, c)``; the image centre is ``((H-1)/2, (W-1)/2)``.
- The centred Gaussian is ``G[r, c] = exp(-(r-cy)^2 / (2 (0.5 H)^2) - (c-cx)^2 / (2 (0.5 W)^2))``.
- The peak is ``argmax M`` (first in row-major order on ties).
- A zoom window is ``(top, left, height, width)`` in integer pixels; the crop is
  ``img[top:top+height, left:left+width]``; it always lies inside the frame and keeps the frame's
  aspect ratio.
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np

INTRINSIC_SCALE = 0.01
# The centre Gaussian's sigma as a fraction of the frame (docs/design.md "Affordance score and intrinsic reward").
SIGMA_FRAC = 0.5


# ---- affordance score ---------------------------------------------------------------------------
@lru_cache(maxsize=16)
def _gaussian(h: int, w: int, sigma_frac: float) -> np.ndarray:
    r = np.arange(h, dtype=np.float64) - (h - 1) / 2.0
    c = np.arange(w, dtype=np.float64) - (w - 1) / 2.0
    g = np.exp(-r[:, None] ** 2 / (2 * (sigma_frac * h) ** 2) - c[None, :] ** 2 / (2 * (sigma_frac * w) ** 2))
    g.setflags(write=False)
    return g


def gaussian_weights(h: int, w: int, sigma_frac: float = SIGMA_FRAC) -> np.ndarray:
    """The centred Gaussian G (H, W), float64, peak 1 at the image centre, sigma = frac * H, frac * W."""
    return _gaussian(int(h), int(w), float(sigma_frac))


def affordance_score(m: np.ndarray, sigma_frac: float = SIGMA_FRAC) -> np.ndarray | float:
    """s = mean(M * G) / mean(G): a centre-weighted mean of the map, in [0, 1].

    ``m`` is ``(H, W)`` (returns a float) or ``(..., H, W)`` (returns an array of the leading shape).
    """
    m = np.asarray(m, dtype=np.float64)
    g = gaussian_weights(m.shape[-2], m.shape[-1], sigma_frac)
    s = (m * g).sum(axis=(-2, -1)) / g.sum()
    return float(s) if s.ndim == 0 else s


INTRINSIC_REWARDS = ("gated", "potential")


class IntrinsicReward:
    """The affordance intrinsic reward, one state per env.

    ``kind="gated"`` (LS-Imagine's gating, the default): ``r_int = scale * s_t`` when ``s_t`` is
    strictly greater than the best score seen so far in the episode, else 0; the best starts at 0
    on :meth:`reset`, so the first positive score of an episode is rewarded and a zero map never is.

    ``kind="potential"``: potential-based shaping with potential ``scale * s`` (Ng et al., 1999),
    ``r_int = scale * (gamma * s_t - s_{t-1})``, 0 on an episode's first frame. It leaves the
    optimal policy unchanged and depends on two consecutive frames only, which a world model's
    state holds, where the gate depends on the whole episode (docs/decisions.md).

    Works for ``num_envs`` envs at once: :meth:`step` takes a scalar (``num_envs == 1``) or an
    array ``(num_envs,)``; :meth:`reset` takes ``None`` (all envs), an index, or a boolean mask
    (e.g. the ``done`` flags of a vector env).
    """

    def __init__(self, num_envs: int = 1, scale: float = INTRINSIC_SCALE, kind: str = "gated",
                 gamma: float = 0.997):
        if kind not in INTRINSIC_REWARDS:
            raise ValueError(f"unknown intrinsic reward {kind!r}; valid: {', '.join(INTRINSIC_REWARDS)}")
        self.num_envs = num_envs
        self.scale = scale
        self.kind = kind
        self.gamma = gamma
        # gated: the episode's best score; potential: the previous frame's score (NaN: none yet)
        self.best = np.full(num_envs, self._start(), dtype=np.float64)
        # gated: the episode's best rewarded zoomed score (`zoomed`)
        self.zoom_best = np.zeros(num_envs, dtype=np.float64)

    def _start(self) -> float:
        return 0.0 if self.kind == "gated" else np.nan

    def reset(self, which=None) -> None:
        which = slice(None) if which is None else np.asarray(which)
        self.best[which] = self._start()
        self.zoom_best[which] = 0.0

    def step(self, score):
        s = np.asarray(score, dtype=np.float64)
        scalar = s.ndim == 0
        s = s.reshape(self.num_envs)
        if self.kind == "gated":
            better = s > self.best
            r = np.where(better, self.scale * s, 0.0)
            self.best = np.where(better, s, self.best)
        else:
            r = np.where(np.isnan(self.best), 0.0, self.scale * (self.gamma * s - self.best))
            self.best = s.copy()
        return float(r[0]) if scalar else r

    __call__ = step

    def zoomed(self, previous: np.ndarray, score, zoom_score, zoomed) -> np.ndarray:
        """LS-Imagine's ``intrinsic_on_zoomed``: the reward of the zoomed frame o'_t, the intrinsic
        head's target on the zoomed posterior. Call after :meth:`step` for the same frames, with
        ``previous`` the ``best`` array from before that step; ``(num_envs,)`` arrays, 0 where not
        ``zoomed``.

        gated: ``scale * s'_t`` where s'_t beats both the episode's best score (s_t included) and
        the episode's best rewarded zoomed score, which it then becomes. potential: the same
        shaping on the zoomed frame, ``scale * (gamma * s'_t - s_{t-1})``, 0 on an episode's first."""
        s = np.asarray(score, dtype=np.float64).reshape(self.num_envs)
        z = np.asarray(zoom_score, dtype=np.float64).reshape(self.num_envs)
        on = np.asarray(zoomed, dtype=bool).reshape(self.num_envs)
        previous = np.asarray(previous, dtype=np.float64).reshape(self.num_envs)
        if self.kind == "gated":
            better = on & (z > np.maximum(previous, s)) & (z > self.zoom_best)
            self.zoom_best = np.where(better, z, self.zoom_best)
            return np.where(better, self.scale * z, 0.0)
        return np.where(on & ~np.isnan(previous), self.scale * (self.gamma * z - previous), 0.0)

    def stream(self, scores: np.ndarray, is_first: np.ndarray, zoom_scores: np.ndarray | None = None,
               zoomed: np.ndarray | None = None):
        """The rewards of ``num_envs`` recorded streams ``(num_envs, T)``, as :meth:`step` gave them
        live: the state is reset where ``is_first`` and before the first step, so a stream that
        starts mid-episode (a wrapped replay ring) gets the episode-start reward there. With
        ``zoom_scores`` and ``zoomed`` (same shape) also the zoomed frames' rewards (:meth:`zoomed`):
        returns ``(rewards, zoom_rewards)``."""
        scores = np.asarray(scores, dtype=np.float64).reshape(self.num_envs, -1)
        is_first = np.asarray(is_first, dtype=bool).reshape(scores.shape)
        self.reset()
        out = np.empty_like(scores)
        zoom_out = np.zeros_like(scores)
        for t in range(scores.shape[1]):
            self.reset(is_first[:, t])
            previous = self.best.copy()
            out[:, t] = self.step(scores[:, t])
            if zoom_scores is not None:
                zoom_out[:, t] = self.zoomed(previous, scores[:, t], np.asarray(zoom_scores)[:, t],
                                             np.asarray(zoomed)[:, t])
        return out if zoom_scores is None else (out, zoom_out)

    def state_dict(self) -> dict:
        return {"best": self.best.copy(), "zoom_best": self.zoom_best.copy(), "scale": self.scale,
                "kind": self.kind, "gamma": self.gamma}

    def load_state_dict(self, d: dict) -> None:
        kind = d.get("kind", "gated")           # checkpoints from before "potential" existed
        if kind != self.kind:
            raise ValueError(f"intrinsic reward state is {kind!r}, this one is {self.kind!r}")
        self.best = np.array(d["best"], dtype=np.float64)
        # Checkpoints from before zoomed rewards: a resumed run restarts its episodes anyway.
        self.zoom_best = np.array(d.get("zoom_best", np.zeros_like(self.best)), dtype=np.float64)
        self.scale = float(d["scale"])
        self.gamma = float(d.get("gamma", self.gamma))


# ---- concentration ------------------------------------------------------------------------------
def excess_kurtosis(m: np.ndarray) -> np.ndarray | float:
    """Excess kurtosis of the pixel values, ``E[(x-mu)^4] / var^2 - 3`` (population moments).

    A constant map (var = 0) has kurtosis 0 by convention. ``(..., H, W)`` accepted.
    """
    x = np.asarray(m, dtype=np.float64)
    x = x.reshape(*x.shape[:-2], -1)
    d = x - x.mean(-1, keepdims=True)
    var = (d ** 2).mean(-1)
    m4 = (d ** 4).mean(-1)
    safe = var > 1e-12
    k = np.where(safe, m4 / np.where(safe, var, 1.0) ** 2 - 3.0, 0.0)
    return float(k) if k.ndim == 0 else k


def concentration(m: np.ndarray) -> np.ndarray | float:
    """p = sigmoid(excess kurtosis of M) * (max M - mean M): high for one sharp peak."""
    x = np.asarray(m, dtype=np.float64)
    k = np.asarray(excess_kurtosis(x))
    flat = x.reshape(*x.shape[:-2], -1)
    p = 1.0 / (1.0 + np.exp(-k)) * np.maximum(flat.max(-1) - flat.mean(-1), 0.0)
    return float(p) if p.ndim == 0 else p


# ---- zoom ---------------------------------------------------------------------------------------
class ZoomWindow(NamedTuple):
    top: int
    left: int
    height: int
    width: int


def peak(m: np.ndarray) -> tuple[int, int]:
    """``(row, col)`` of the map's maximum (first in row-major order on ties)."""
    m = np.asarray(m)
    r, c = np.unravel_index(int(np.argmax(m)), m.shape)
    return int(r), int(c)


def peak_area(m: np.ndarray, rel: float = 0.5) -> int:
    """Area in pixels of the peak region: pixels with ``M >= rel * max M`` (0 for an all-zero map)."""
    m = np.asarray(m, dtype=np.float64)
    mx = m.max()
    return 0 if mx <= 0 else int((m >= rel * mx).sum())


def zoom_window(m: np.ndarray, *, rel: float = 0.5, fill: float = 0.1, min_frac: float = 0.25,
                max_frac: float = 1.0) -> ZoomWindow:
    """The zoom-in window around the affordance peak, sized by the peak region's area.

    The window keeps the frame's aspect ratio, side fraction
    ``f = clip(sqrt(A / (fill * H * W)), min_frac, max_frac)`` of the frame, with ``A`` =
    :func:`peak_area` (pixels at or above ``rel`` of the maximum): after zooming the peak region
    covers about ``fill`` of the view (a tenth by default), as if the agent had walked up to it.
    (0.1 was picked by measuring oracle rollouts: at 0.25 most jumps overshoot what the agent
    ever reaches and their Delta hits the cap; see docs/affordance.md.)
    ``min_frac`` bounds the magnification (4x by default). Height ``round(f H)``, width ``round(f W)``
    (at least 1), centred on :func:`peak` (the centre pixel is ``top + height // 2``,
    ``left + width // 2``) and then shifted to lie inside the frame.
    """
    m = np.asarray(m)
    h, w = m.shape[-2:]
    area = peak_area(m, rel)
    f = float(np.clip(np.sqrt(area / (fill * h * w)), min_frac, max_frac))
    wh, ww = max(1, int(round(f * h))), max(1, int(round(f * w)))
    r, c = peak(m)
    top = int(np.clip(r - wh // 2, 0, h - wh))
    left = int(np.clip(c - ww // 2, 0, w - ww))
    return ZoomWindow(top, left, wh, ww)


def crop_resize(img: np.ndarray, window: ZoomWindow, out_hw: tuple[int, int] | None = None,
                mode: str = "bilinear") -> np.ndarray:
    """Crop ``img`` (H, W) or (H, W, C) to ``window`` and resize to ``out_hw`` (default: img's size).

    ``bilinear`` samples output pixel ``i`` at source coordinate ``(i + 0.5) * in / out - 0.5``
    (pixel centres aligned, edges clamped: the ``align_corners=False`` convention); ``nearest``
    takes source pixel ``floor((i + 0.5) * in / out)``. uint8 input gives uint8 output (rounded),
    float input gives float output.
    """
    img = np.asarray(img)
    out_h, out_w = out_hw or img.shape[:2]
    t, l, h, w = window
    crop = img[t:t + h, l:l + w]
    if mode == "nearest":
        ri = np.minimum(((np.arange(out_h) + 0.5) * h / out_h).astype(int), h - 1)
        ci = np.minimum(((np.arange(out_w) + 0.5) * w / out_w).astype(int), w - 1)
        return crop[ri][:, ci].copy()
    if mode != "bilinear":
        raise ValueError(f"mode must be 'bilinear' or 'nearest', not {mode!r}")

    def axis(n_in, n_out):
        x = np.clip((np.arange(n_out) + 0.5) * n_in / n_out - 0.5, 0, n_in - 1)
        i0 = np.floor(x).astype(int)
        i1 = np.minimum(i0 + 1, n_in - 1)
        return i0, i1, x - i0

    r0, r1, fr = axis(h, out_h)
    c0, c1, fc = axis(w, out_w)
    src = crop.astype(np.float64)
    if src.ndim == 2:
        src = src[..., None]
    fr = fr[:, None, None]
    fc = fc[None, :, None]
    top = src[r0][:, c0] * (1 - fc) + src[r0][:, c1] * fc
    bot = src[r1][:, c0] * (1 - fc) + src[r1][:, c1] * fc
    out = top * (1 - fr) + bot * fr
    if img.ndim == 2:
        out = out[..., 0]
    if img.dtype == np.uint8:
        return np.clip(np.rint(out), 0, 255).astype(np.uint8)
    return out.astype(img.dtype if np.issubdtype(img.dtype, np.floating) else np.float64)


def zoom_observation(rgb: np.ndarray, m: np.ndarray, **window_kwargs) -> tuple[np.ndarray, ZoomWindow]:
    """o'_t: the frame cropped to :func:`zoom_window` of ``m`` and upsampled to the frame's size."""
    win = zoom_window(m, **window_kwargs)
    return crop_resize(rgb, win), win


def peak_near_centre(m: np.ndarray, frac: float = 0.5) -> bool:
    """Whether the peak lies in the central box covering ``frac`` of the height and of the width:
    ``|r - cy| <= frac * H / 2`` and ``|c - cx| <= frac * W / 2`` (centre ``((H-1)/2, (W-1)/2)``)."""
    m = np.asarray(m)
    h, w = m.shape[-2:]
    r, c = peak(m)
    return abs(r - (h - 1) / 2) <= frac * h / 2 and abs(c - (w - 1) / 2) <= frac * w / 2
