"""Output distributions of the DreamerV3 recipe.

All distributions take raw network outputs and expose `log_prob(target)` (summed over event
dimensions), `mean` and `mode()`; the losses are negative log-likelihoods. They compute in
float32 whatever the network's output dtype: under bfloat16 autocast (AgentConfig.precision) only
the matmuls and convs run in bfloat16, as in DreamerV3, while log-probs, KLs and the 255-bin
softmaxes keep float32 precision.

  symlog(x) = sign(x) ln(1 + |x|),   symexp(y) = sign(y) (exp(|y|) - 1)

TwoHot: a categorical over bins b_i equally spaced in symlog space. A target y = symlog(x) with
b_k <= y < b_{k+1} is encoded as weight (b_{k+1} - y) / (b_{k+1} - b_k) on k and the rest on k+1;
the prediction is symexp(sum_i p_i b_i), so encode -> decode is exact inside the bin range.
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

import torch
import torch.nn.functional as F

Tensor = torch.Tensor


def full_precision(x: Tensor) -> Tensor:
    """Half-precision network outputs -> float32; float32 / float64 unchanged."""
    return x.float() if x.dtype in (torch.bfloat16, torch.float16) else x


def per_row(generators: Sequence[torch.Generator], like: Tensor,
            draw: Callable[[Tensor, torch.Generator], Tensor]) -> Tensor:
    """`draw(like[i:i+1], generators[i])` for every leading row i, concatenated: each row's draws
    come from its own stream, whatever the other rows are (evaluation's per-episode generators)."""
    if len(generators) != like.shape[0]:
        raise ValueError(f"one generator per row: got {len(generators)} for {like.shape[0]} rows")
    return torch.cat([draw(like[i:i + 1], g) for i, g in enumerate(generators)])


def symlog(x: Tensor) -> Tensor:
    return torch.sign(x) * torch.log1p(torch.abs(x))


def symexp(x: Tensor) -> Tensor:
    return torch.sign(x) * torch.expm1(torch.abs(x))


def symlog_bins(num: int = 255, low: float = -20.0, high: float = 20.0, device=None) -> Tensor:
    return torch.linspace(low, high, num, device=device)


def twohot_encode(y: Tensor, bins: Tensor) -> Tensor:
    """Two-hot weights (..., num_bins) of `y` (already in bin space); values outside are clamped."""
    y = y.clamp(bins[0], bins[-1])
    below = (torch.searchsorted(bins, y.contiguous(), right=True) - 1).clamp(0, len(bins) - 2)
    above = below + 1
    w_above = (y - bins[below]) / (bins[above] - bins[below])
    return (F.one_hot(below, len(bins)) * (1 - w_above).unsqueeze(-1)
            + F.one_hot(above, len(bins)) * w_above.unsqueeze(-1))


class TwoHot:
    """Symlog two-hot distribution over a scalar; logits (..., num_bins)."""

    def __init__(self, logits: Tensor, bins: Tensor):
        assert logits.shape[-1] == bins.shape[0], (logits.shape, bins.shape)
        self.logits, self.bins = full_precision(logits), bins
        self.probs = torch.softmax(self.logits, -1)

    @property
    def mean(self) -> Tensor:
        return symexp((self.probs * self.bins).sum(-1))

    def mode(self) -> Tensor:
        return self.mean

    def log_prob(self, x: Tensor) -> Tensor:
        target = twohot_encode(symlog(x), self.bins)
        return (target * torch.log_softmax(self.logits, -1)).sum(-1)


class OneHotCategorical:
    """Categorical over the last axis with `unimix` uniform mixing, sampled as a one-hot with
    straight-through gradients. probs = (1 - unimix) softmax(logits) + unimix / K keeps every
    probability above unimix / K, which bounds KL terms and keeps the actor exploring."""

    def __init__(self, logits: Tensor, unimix: float = 0.0):
        probs = torch.softmax(full_precision(logits), -1)
        if unimix > 0:
            probs = (1 - unimix) * probs + unimix / probs.shape[-1]
        self.probs = probs
        self.logits = torch.log(probs)

    @property
    def mean(self) -> Tensor:
        return self.probs

    def mode(self) -> Tensor:
        hard = F.one_hot(self.probs.argmax(-1), self.probs.shape[-1]).to(self.probs.dtype)
        return hard + self.probs - self.probs.detach()

    def sample(self, generator: Sequence[torch.Generator] | None = None) -> Tensor:
        """A one-hot draw from torch's global RNG, or from one `generator` per leading row."""
        classes = self.probs.shape[-1]

        def draw(probs: Tensor, g: torch.Generator | None) -> Tensor:
            return torch.multinomial(probs.reshape(-1, classes).detach(), 1, generator=g).reshape(probs.shape[:-1])

        index = draw(self.probs, None) if generator is None else per_row(generator, self.probs, draw)
        hard = F.one_hot(index, self.probs.shape[-1]).to(self.probs.dtype)
        return hard + self.probs - self.probs.detach()

    def log_prob(self, onehot: Tensor) -> Tensor:
        return (onehot * self.logits).sum(-1)

    def entropy(self) -> Tensor:
        return -(self.probs * self.logits).sum(-1)


class BoundedNormal:
    """DreamerV3's actor for continuous actions in [-1, 1], independent over the last axis:

      mean = tanh(m),   std = (max_std - min_std) sigmoid(s + 2) + min_std,   [m, s] = raw output

    The +2 starts the std near max_std (broad exploration); min_std keeps it from collapsing.
    Samples are not squashed: the agent clips them to [-1, 1] where they enter the env and the
    world model, and REINFORCE takes the log-probability of the sample itself."""

    def __init__(self, raw: Tensor, min_std: float = 0.1, max_std: float = 1.0):
        m, s = full_precision(raw).chunk(2, -1)
        self.loc = torch.tanh(m)
        self.std = (max_std - min_std) * torch.sigmoid(s + 2.0) + min_std

    @property
    def mean(self) -> Tensor:
        return self.loc

    def mode(self) -> Tensor:
        return self.loc

    def sample(self, generator: Sequence[torch.Generator] | None = None) -> Tensor:
        """A draw from torch's global RNG, or from one `generator` per leading row."""
        if generator is None:
            noise = torch.randn_like(self.loc)
        else:
            noise = per_row(generator, self.loc, lambda loc, g: torch.randn(loc.shape, generator=g, dtype=loc.dtype,
                                                                             device=loc.device))
        return (self.loc + self.std * noise).detach()

    def log_prob(self, x: Tensor) -> Tensor:
        z = (x - self.loc) / self.std
        return (-0.5 * z ** 2 - torch.log(self.std) - 0.5 * math.log(2 * math.pi)).sum(-1)

    def entropy(self) -> Tensor:
        return (torch.log(self.std) + 0.5 * math.log(2 * math.pi * math.e)).sum(-1)


def categorical_kl(p_logits: Tensor, q_logits: Tensor) -> Tensor:
    """KL(p || q) for (..., latents, classes) log-probabilities, summed over latents and classes."""
    p = torch.exp(p_logits)
    return (p * (p_logits - q_logits)).sum((-2, -1))


class Bernoulli:
    """Bernoulli from a logit (..., 1) over a binary target (...)."""

    def __init__(self, logits: Tensor):
        self.logits = full_precision(logits).squeeze(-1)

    @property
    def mean(self) -> Tensor:
        return torch.sigmoid(self.logits)

    def mode(self) -> Tensor:
        return (self.logits > 0).to(self.logits.dtype)

    def log_prob(self, x: Tensor) -> Tensor:
        return -F.binary_cross_entropy_with_logits(self.logits, x.to(self.logits.dtype), reduction="none")


class MSE:
    """Gaussian with unit variance up to constants: log_prob = -sum of squared errors over the
    last `dims` axes. With `symlog`, the prediction lives in symlog space (symlog MSE)."""

    def __init__(self, pred: Tensor, dims: int = 1, symlog_space: bool = False):
        self.pred, self.dims, self.symlog_space = full_precision(pred), dims, symlog_space

    @property
    def mean(self) -> Tensor:
        return symexp(self.pred) if self.symlog_space else self.pred

    def mode(self) -> Tensor:
        return self.mean

    def log_prob(self, x: Tensor) -> Tensor:
        target = symlog(x) if self.symlog_space else x
        assert target.shape == self.pred.shape, (target.shape, self.pred.shape)
        return -((self.pred - target) ** 2).sum(tuple(range(-self.dims, 0)))
