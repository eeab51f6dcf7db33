"""DreamerV3 world model: encoder, RSSM, decoder and prediction heads, with its loss.

  L = recon_scale * sum_k -ln p(o^k_t | f_t) + sum_heads scale * -ln p(y_t | f_t) + L_KL

averaged over (B, T). Heads (reward, continue, and whatever an extension adds) live in a
ModuleDict built from `WorldModelConfig.heads`. Optional masks: a head's own `mask` key, and a
global batch key "loss_mask" (B, T) applied to every term.
"""

from __future__ import annotations

from typing import Callable

import gymnasium as gym
import torch
import torch.nn.functional as F
from torch import nn

from .config import HeadConfig, WorldModelConfig
from .distributions import MSE, Bernoulli, TwoHot, symlog_bins
from .networks import Head, MultiDecoder, MultiEncoder, split_keys
from .rssm import RSSM, Latent, kl_loss

Tensor = torch.Tensor
Dist = TwoHot | Bernoulli | MSE


def masked_mean(x: Tensor, mask: Tensor | None) -> Tensor:
    """Mean of x (B, T) over the steps where mask is non-zero (all steps without a mask)."""
    if mask is None:
        return x.mean()
    assert mask.shape == x.shape, (mask.shape, x.shape)
    return (x * mask).sum() / mask.sum().clamp(min=1.0)


class WorldModel(nn.Module):
    def __init__(self, obs_space: gym.spaces.Dict, num_actions: int, cfg: WorldModelConfig, continuous: bool = False):
        super().__init__()
        if continuous and cfg.rssm.extra_actions:
            raise ValueError("world-model-only actions (rssm.extra_actions) need a Discrete action space")
        self.cfg = cfg
        self.num_actions, self.continuous = num_actions, continuous
        self.image_keys, self.vector_keys = split_keys(obs_space)
        self.encoder = MultiEncoder(obs_space, cfg.encoder_cnn, cfg.encoder_mlp, cfg.symlog_inputs)
        self.rssm = RSSM(cfg.rssm, self.encoder.out_dim, num_actions + cfg.rssm.extra_actions)
        self.feat_dim = self.rssm.feat_dim
        cond = cfg.rssm.cond_dim
        self.decoder = MultiDecoder(self.feat_dim + cond, obs_space, cfg.decoder_cnn, cfg.decoder_mlp)
        names = [h.name for h in cfg.heads]
        assert len(set(names)) == len(names) and "cont" in names, "heads need unique names and a 'cont' head"
        self.head_cfgs = {h.name: h for h in cfg.heads}
        self.heads = nn.ModuleDict({
            h.name: Head(self.feat_dim * h.input_features + (cond if h.conditioned else 0),
                         self._out_dim(h), cfg.head_mlp(h), h.zero_init)
            for h in cfg.heads})
        self.register_buffer("bins", symlog_bins(cfg.bins), persistent=False)

    def _out_dim(self, h: HeadConfig) -> int:
        return {"twohot": self.cfg.bins, "bernoulli": 1}.get(h.dist, h.out_dim)

    # -- inputs -------------------------------------------------------------------------------
    def preprocess(self, obs: dict[str, Tensor]) -> dict[str, Tensor]:
        """uint8 images (..., H, W, C) -> float (..., C, H, W) in [-0.5, 0.5]; adds "cont" =
        1 - is_terminal when is_terminal is present. Other keys pass through."""
        out = dict(obs)
        for k in self.image_keys:
            out[k] = obs[k].movedim(-1, -3).float() / 255.0 - 0.5
        for k in self.vector_keys:
            out[k] = obs[k].float()
        if "is_terminal" in obs:
            out["cont"] = 1.0 - obs["is_terminal"].float()
        return out

    def encode(self, data: dict[str, Tensor]) -> Tensor:
        """Preprocessed observations with leading dims L -> embedding (*L, E)."""
        lead = data[(self.image_keys + self.vector_keys)[0]].shape[:-3 if self.image_keys else -1]
        flat = {k: data[k].reshape(-1, *data[k].shape[len(lead):]) for k in self.image_keys + self.vector_keys}
        embed = self.encoder(flat)
        return embed.reshape(*lead, embed.shape[-1])  # explicit size: lead may hold 0 steps

    def action_input(self, action: Tensor) -> Tensor:
        """Replayed actions -> the RSSM's action input: int64 indices (...) -> one-hot over env +
        world-model-only actions; continuous vectors (..., A) pass through as float."""
        if self.continuous:
            return action.float()
        return F.one_hot(action.long(), self.rssm.action_dim).float()

    def pad_action(self, action: Tensor) -> Tensor:
        """The actor's action -> the RSSM's input: an env-action one-hot (..., num_actions) padded to
        (..., num_actions + extra_actions); a continuous sample clipped to [-1, 1], the range the
        env receives and the replay holds."""
        if self.continuous:
            return action.clamp(-1.0, 1.0)
        return F.pad(action, (0, self.rssm.action_dim - action.shape[-1]))

    def _with_cond(self, feat: Tensor, cond: Tensor | None) -> Tensor:
        if self.cfg.rssm.cond_dim == 0:
            return feat
        assert cond is not None and cond.shape[:-1] == feat.shape[:-1], "wm_cond must match feat"
        return torch.cat([feat, cond], -1)

    # -- predictions --------------------------------------------------------------------------
    def decode(self, feat: Tensor, cond: Tensor | None = None) -> dict[str, MSE]:
        """Decoder distributions for features (*L, F); images (*L, C, H, W) in [-0.5, 0.5]."""
        lead = feat.shape[:-1]
        x = self._with_cond(feat, cond)
        dists = self.decoder(x.reshape(-1, x.shape[-1]))
        return {k: MSE(d.pred.reshape(*lead, *d.pred.shape[1:]), d.dims, d.symlog_space) for k, d in dists.items()}

    def head_input(self, name: str, feat: Tensor, cond: Tensor | None) -> Tensor:
        return self._with_cond(feat, cond) if self.head_cfgs[name].conditioned else feat

    def head_inputs(self, feat: Tensor, data: dict[str, Tensor]) -> dict[str, Tensor]:
        """Input of every head during training. Extensions whose heads read more than [f_t]
        (input_features > 1) override this."""
        return {name: self.head_input(name, feat, data.get("wm_cond")) for name in self.heads}

    def head_dist(self, name: str, x: Tensor) -> Dist:
        out = self.heads[name](x)
        kind = self.head_cfgs[name].dist
        if kind == "twohot":
            return TwoHot(out, self.bins)
        if kind == "bernoulli":
            return Bernoulli(out)
        return MSE(out, dims=1, symlog_space=kind == "symlog_mse")

    def imagined_reward(self, feat: Tensor, cond: Tensor | None = None) -> Tensor:
        """Sum of the means of all heads marked imagined_reward; (*L, F) -> (*L,)."""
        return sum(self.head_dist(h.name, self.head_input(h.name, feat, cond)).mean
                   for h in self.cfg.heads if h.imagined_reward)

    def continue_prob(self, feat: Tensor, cond: Tensor | None = None) -> Tensor:
        return self.head_dist("cont", self.head_input("cont", feat, cond)).mean

    # -- training -----------------------------------------------------------------------------
    def loss(self, data: dict[str, Tensor]) -> tuple[Tensor, Latent, dict[str, Tensor]]:
        """World-model loss on a preprocessed batch (B, T, ...). Returns (loss, posteriors, metrics)."""
        cfg = self.cfg
        action = self.action_input(data["action"])
        batch, steps = action.shape[:2]
        embed = self.encode(data)
        assert embed.shape == (batch, steps, self.encoder.out_dim), embed.shape
        post, prior = self.rssm.observe(embed, action, data["is_first"], data.get("wm_cond"))
        feat = post.feat()
        mask = data.get("loss_mask")
        mask = None if mask is None else mask.float()
        metrics: dict[str, Tensor] = {}

        recon = sum(-d.log_prob(data[k]) for k, d in self.decode(feat, data.get("wm_cond")).items())
        metrics["loss/recon"] = masked_mean(recon, mask)
        total = cfg.recon_scale * metrics["loss/recon"]

        for name, x in self.head_inputs(feat, data).items():
            h = self.head_cfgs[name]
            head_mask = mask
            if h.mask is not None:
                own = data[h.mask].float()
                head_mask = own if head_mask is None else head_mask * own
            nll = -self.head_dist(name, x).log_prob(data[h.target])
            metrics[f"loss/{name}"] = masked_mean(nll, head_mask)
            total = total + h.scale * metrics[f"loss/{name}"]

        kl, kl_parts = kl_loss(post, prior, cfg.free_nats, cfg.dyn_scale, cfg.rep_scale)
        metrics["loss/kl"] = masked_mean(kl, mask)
        metrics.update({k: v.mean() for k, v in kl_parts.items()})
        total = total + metrics["loss/kl"]
        metrics["loss/world_model"] = total
        return total, post, metrics

    def imagine(self, start: Latent, policy: Callable[[Latent], Tensor], horizon: int,
                cond: Tensor | None = None) -> tuple[Latent, Tensor]:
        """Roll the prior forward from `start` (N, ...) with env actions a_t = policy(s_t) (one-hot or
        continuous samples).
        Returns states (N, horizon + 1, ...) with s_0 = start, and actions (N, horizon, A)."""
        states, actions = [start], []
        for _ in range(horizon):
            action = policy(states[-1])
            actions.append(action)
            states.append(self.rssm.img_step(states[-1], self.pad_action(action), cond))
        return Latent.stack(states), torch.stack(actions, 1)
