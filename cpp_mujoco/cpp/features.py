"""Features f(o) for the cosine similarities of PACC (Eq. 15) and DMIS (Eqs. 6, 21).

docs/design.md "Cognitive features f(o)": f(o) is the world model's encoder embedding (detached),
centred by a running mean and L2-normalised.  Raw post-activation embeddings are all non-negative and share a large common
component, so every raw cosine is close to 1; centring removes that component.

Numpy only.  One :class:`FeatureNormalizer` is shared by all envs of a run (the embedding statistics
do not depend on the env), so it accepts a single vector ``(D,)`` or a batch ``(N, D)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["FeatureConfig", "FeatureNormalizer", "cosine_similarity", "l2_normalize"]


@dataclass
class FeatureConfig:
    center: bool = True
    """Subtract the running mean before normalising (False: plain L2 normalisation)."""
    mean_decay: float = 0.999
    """Running mean: an exact average of the first 1/(1-decay) samples, then an EMA with this decay
    (the embedding drifts while the encoder trains; 0.999 is a horizon of about one episode)."""
    eps: float = 1e-8
    """A centred vector shorter than this maps to the zero vector (cosine 0 with everything)."""


def l2_normalize(x: np.ndarray, eps: float = 1e-8) -> np.ndarray:
    """Row-wise L2 normalisation; rows with norm <= eps become zeros."""
    x = np.asarray(x, dtype=np.float32)
    norm = np.linalg.norm(x, axis=-1, keepdims=True)
    safe = np.where(norm > eps, norm, 1.0)
    return np.where(norm > eps, x / safe, 0.0).astype(np.float32)


def cosine_similarity(f: np.ndarray, bank: np.ndarray, eps: float = 1e-8) -> np.ndarray:
    """cos(f, bank[i]) for every row i of ``bank`` (shape (n, D)) -> (n,) float64.

    Works for any vectors; for features from :class:`FeatureNormalizer` (unit norm) it is a dot product.
    """
    f = np.asarray(f, dtype=np.float32).reshape(-1)
    bank = np.asarray(bank, dtype=np.float32).reshape(-1, f.shape[0])
    nf = float(np.linalg.norm(f))
    nb = np.linalg.norm(bank, axis=1)
    denom = nf * nb
    dots = bank @ f
    out = np.zeros(bank.shape[0], dtype=np.float64)
    ok = denom > eps
    out[ok] = dots[ok] / denom[ok]
    return out


class FeatureNormalizer:
    """f(o) = (e - mu) / ||e - mu||, mu a running mean of the embeddings e seen so far.

    ``__call__`` centres with the mean *before* this sample is included, then updates the mean
    (so the very first feature is e / ||e||, not the zero vector).
    """

    def __init__(self, dim: int, cfg: FeatureConfig | None = None):
        self.cfg = cfg or FeatureConfig()
        self.dim = int(dim)
        self.mean = np.zeros(self.dim, dtype=np.float64)
        self.count = 0

    def __call__(self, embedding: np.ndarray, update: bool = True) -> np.ndarray:
        e = np.asarray(embedding, dtype=np.float64)
        if e.shape[-1] != self.dim or e.ndim not in (1, 2):
            raise ValueError(f"embedding must have shape ({self.dim},) or (N, {self.dim}), got {e.shape}")
        x = e - self.mean if self.cfg.center else e
        out = l2_normalize(x, self.cfg.eps)
        if update and self.cfg.center:
            self.update(e)
        return out

    def update(self, embedding: np.ndarray) -> None:
        e = np.asarray(embedding, dtype=np.float64).reshape(-1, self.dim)
        n = e.shape[0]
        self.count += n
        w = max(n / self.count, 1.0 - self.cfg.mean_decay ** n)
        self.mean += w * (e.mean(axis=0) - self.mean)

    def state_dict(self) -> dict:
        return {"dim": self.dim, "mean": self.mean.copy(), "count": int(self.count)}

    def load_state_dict(self, state: dict) -> None:
        mean = np.asarray(state["mean"], dtype=np.float64)
        if int(state["dim"]) != self.dim or mean.shape != (self.dim,):
            raise ValueError(
                f"FeatureNormalizer state has dim {state['dim']} / mean shape {mean.shape}, "
                f"this normaliser has dim {self.dim}")
        self.mean = mean.copy()
        self.count = int(state["count"])
