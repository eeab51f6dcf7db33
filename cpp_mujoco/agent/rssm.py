"""Recurrent State-Space Model (DreamerV3).

State s_t = (h_t, z_t): deterministic GRU state h_t (`deter`) and `stoch` one-hot categorical
latents z_t of `classes` each. Feature f_t = [h_t, flatten(z_t)].

  sequence model   h_t = GRU(h_{t-1}, MLP([z_{t-1}, a_{t-1}]))
  prior            z_t ~ p(z_t | h_t [, c_t])         (c: optional conditioning, e.g. CPP's phase)
  posterior        z_t ~ q(z_t | h_t, e_t)             (e: encoder embedding of o_t)

Both latent distributions use 1% unimix. On `is_first` the previous state and action are reset
to the learned initial state and zero, so sequences may span episode boundaries.

Draws come from torch's global RNG (training), or with `generator` from one torch.Generator per
batch row (evaluation: each episode's own stream, so its latents do not depend on which other
episodes share the batch; docs/design.md "Training and evaluation").
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import torch
from torch import nn

from .config import RSSMConfig
from .distributions import OneHotCategorical, categorical_kl
from .networks import LN_EPS, init_weights

Tensor = torch.Tensor


class Latent(NamedTuple):
    """RSSM state; leading dims are batch (and time). logits are the unimixed log-probs."""

    deter: Tensor  # (..., deter)
    stoch: Tensor  # (..., stoch, classes) one-hot sample
    logits: Tensor  # (..., stoch, classes)

    def feat(self) -> Tensor:
        return torch.cat([self.deter, self.stoch.flatten(-2)], -1)

    def map(self, fn) -> "Latent":
        return Latent(*(fn(x) for x in self))

    @staticmethod
    def stack(latents: list["Latent"], dim: int = 1) -> "Latent":
        return Latent(*(torch.stack(xs, dim) for xs in zip(*latents)))


class LayerNormGRU(nn.Module):
    """GRU cell with LayerNorm on the gate pre-activations (DreamerV3):
    r, c, u = split(LN(W [x, h])); c = tanh(sigmoid(r) * c); u = sigmoid(u - 1); h' = u c + (1 - u) h.
    The -1 bias on the update gate makes the cell keep its state by default."""

    def __init__(self, in_dim: int, deter: int):
        super().__init__()
        self.linear = nn.Linear(in_dim + deter, 3 * deter, bias=False)
        self.norm = nn.LayerNorm(3 * deter, eps=LN_EPS)

    def forward(self, x: Tensor, h: Tensor) -> Tensor:
        reset, cand, update = self.norm(self.linear(torch.cat([x, h], -1))).chunk(3, -1)
        cand = torch.tanh(torch.sigmoid(reset) * cand)
        update = torch.sigmoid(update - 1)
        return update * cand + (1 - update) * h


def _hidden(in_dim: int, hidden: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(in_dim, hidden, bias=False), nn.LayerNorm(hidden, eps=LN_EPS), nn.SiLU())


class RSSM(nn.Module):
    def __init__(self, cfg: RSSMConfig, embed_dim: int, action_dim: int):
        super().__init__()
        self.cfg = cfg
        self.action_dim = action_dim
        self.stoch_dim = cfg.stoch * cfg.classes
        self.feat_dim = cfg.deter + self.stoch_dim
        self.img_in = _hidden(self.stoch_dim + action_dim, cfg.hidden)
        self.gru = LayerNormGRU(cfg.hidden, cfg.deter)
        self.prior_net = nn.Sequential(_hidden(cfg.deter + cfg.cond_dim, cfg.hidden),
                                       nn.Linear(cfg.hidden, self.stoch_dim))
        self.post_net = nn.Sequential(_hidden(cfg.deter + embed_dim, cfg.hidden),
                                      nn.Linear(cfg.hidden, self.stoch_dim))
        self.initial_deter = nn.Parameter(torch.zeros(cfg.deter))
        init_weights(self)

    def _dist(self, flat_logits: Tensor) -> OneHotCategorical:
        logits = flat_logits.reshape(*flat_logits.shape[:-1], self.cfg.stoch, self.cfg.classes)
        return OneHotCategorical(logits, self.cfg.unimix)

    def _cond(self, cond: Tensor | None, batch: int) -> Tensor:
        if self.cfg.cond_dim == 0:
            return torch.zeros(batch, 0, device=self.initial_deter.device)
        assert cond is not None and cond.shape == (batch, self.cfg.cond_dim), "wm_cond required"
        return cond

    def initial(self, batch: int, cond: Tensor | None = None) -> Latent:
        """Learned initial state: h_0 = tanh(w), z_0 = mode of the prior at h_0."""
        deter = torch.tanh(self.initial_deter).expand(batch, -1)
        dist = self._dist(self.prior_net(torch.cat([deter, self._cond(cond, batch)], -1)))
        return Latent(deter, dist.mode(), dist.logits)

    def img_step(self, prev: Latent, action: Tensor, cond: Tensor | None = None, sample: bool = True,
                 generator: Sequence[torch.Generator] | None = None) -> Latent:
        """One prior step: (s_{t-1}, a_{t-1} one-hot) -> s_t without seeing o_t. `generator`: one per
        batch row to draw z_t from (default: the global RNG)."""
        batch = action.shape[0]
        assert action.shape == (batch, self.action_dim), action.shape
        x = self.img_in(torch.cat([prev.stoch.flatten(-2), action], -1))
        deter = self.gru(x, prev.deter)
        dist = self._dist(self.prior_net(torch.cat([deter, self._cond(cond, batch)], -1)))
        return Latent(deter, dist.sample(generator) if sample else dist.mode(), dist.logits)

    def obs_step(self, prev: Latent, prev_action: Tensor, embed: Tensor, is_first: Tensor,
                 cond: Tensor | None = None, generator: Sequence[torch.Generator] | None = None
                 ) -> tuple[Latent, Latent]:
        """Prior and posterior of step t. Where is_first, (s_{t-1}, a_{t-1}) restart from the initial
        state and a zero action. Returns (posterior, prior). `generator`: one per batch row, for
        both draws (default: the global RNG)."""
        batch = embed.shape[0]
        first = is_first.bool().reshape(batch)

        def reset(x: Tensor, initial: Tensor) -> Tensor:
            return torch.where(first.reshape(batch, *[1] * (x.dim() - 1)), initial, x)

        prev = Latent(*(reset(x, i) for x, i in zip(prev, self.initial(batch, cond))))
        prior = self.img_step(prev, reset(prev_action, torch.zeros_like(prev_action)), cond, generator=generator)
        dist = self._dist(self.post_net(torch.cat([prior.deter, embed], -1)))
        return Latent(prior.deter, dist.sample(generator), dist.logits), prior

    def observe(self, embed: Tensor, action: Tensor, is_first: Tensor, cond: Tensor | None = None,
                state: Latent | None = None) -> tuple[Latent, Latent]:
        """Filter a sequence. embed (B, T, E); action (B, T, A) one-hot, action[:, t] led to o_t;
        is_first (B, T). Returns posteriors and priors with leading dims (B, T)."""
        batch, steps = embed.shape[:2]
        assert action.shape[:2] == (batch, steps) and is_first.shape == (batch, steps)
        state = self.initial(batch, None if cond is None else cond[:, 0]) if state is None else state
        posts, priors = [], []
        for t in range(steps):
            state, prior = self.obs_step(state, action[:, t], embed[:, t], is_first[:, t],
                                         None if cond is None else cond[:, t])
            posts.append(state)
            priors.append(prior)
        return Latent.stack(posts), Latent.stack(priors)


def kl_loss(post: Latent, prior: Latent, free_nats: float, dyn_scale: float, rep_scale: float
            ) -> tuple[Tensor, dict[str, Tensor]]:
    """KL balancing with free bits (DreamerV3), per step (...):
      dyn = max(free, KL(sg(q) || p))   trains the prior towards the posterior,
      rep = max(free, KL(q || sg(p)))   trains the posterior (encoder) towards the prior,
      loss = dyn_scale * dyn + rep_scale * rep."""
    dyn_kl = categorical_kl(post.logits.detach(), prior.logits)
    rep_kl = categorical_kl(post.logits, prior.logits.detach())
    dyn = torch.clamp(dyn_kl, min=free_nats)
    rep = torch.clamp(rep_kl, min=free_nats)
    return dyn_scale * dyn + rep_scale * rep, {"dyn_kl": dyn_kl, "rep_kl": rep_kl}
