"""Actor-critic learned in imagination (DreamerV3), for discrete or continuous actions.

Along an imagined trajectory s_0..s_H with actions a_0..a_{H-1}, predicted rewards r_1..r_H,
continue probabilities c_1..c_H (c_0: the real step's 1 - is_terminal) and critic values v_t:

  lambda return   R_H = v_H,   R_t = r_{t+1} + gamma c_{t+1} ((1 - lam) v_{t+1} + lam R_{t+1})
  weights         w_t = c_0 prod_{k=1..t} gamma c_k           (stop imagining past episode ends)
  normaliser      S = max(1, EMA(P95(R)) - EMA(P5(R)))
  actor (REINFORCE)  L_pi = -mean_t w_t [ ln pi(a_t|s_t) sg((R_t - v_t) / S) + eta H(pi(.|s_t)) ]
  critic (two-hot)   L_v  = -mean_t w_t [ ln p_v(sg R_t | s_t) + reg ln p_v(sg v_slow(s_t) | s_t) ]

v_slow is an EMA copy of the critic (rate 0.02), a regression target that keeps the critic from
drifting fast. pi is a one-hot categorical for discrete actions and a `BoundedNormal` for
continuous ones; both learn by the REINFORCE term above, as in the DreamerV3 of 2025 (its first
version backpropagated through the dynamics for continuous actions; here trajectories are detached
from the world model, docs/decisions.md "Continuous actions learn by REINFORCE").
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import torch
from torch import nn

from .config import BehaviorConfig
from .distributions import BoundedNormal, OneHotCategorical, TwoHot, symlog_bins
from .networks import Head

Tensor = torch.Tensor


def lambda_return(reward: Tensor, value: Tensor, discount: Tensor, lam: float) -> Tensor:
    """TD(lambda) returns R_0..R_{H-1}.

    reward, discount: (N, H) for the arrivals t = 1..H (discount = gamma * continue);
    value: (N, H + 1) for t = 0..H. Returns (N, H)."""
    horizon = reward.shape[1]
    assert discount.shape == reward.shape and value.shape == (reward.shape[0], horizon + 1)
    returns = [value[:, -1]]
    for t in reversed(range(horizon)):
        next_value = (1 - lam) * value[:, t + 1] + lam * returns[-1]
        returns.append(reward[:, t] + discount[:, t] * next_value)
    return torch.stack(returns[::-1][:-1], 1)


class ReturnNormalizer(nn.Module):
    """EMA of the low/high return percentiles; `scale()` = max(max_scale, high - low). Dividing
    advantages by it makes the entropy coefficient meaningful across reward scales, while never
    amplifying small returns (the max with 1)."""

    def __init__(self, low: float = 0.05, high: float = 0.95, rate: float = 0.01, max_scale: float = 1.0):
        super().__init__()
        self.register_buffer("quantiles", torch.tensor([low, high]))
        self.register_buffer("ema", torch.zeros(2))
        self.rate, self.max_scale = rate, max_scale

    @torch.no_grad()
    def update(self, returns: Tensor) -> None:
        q = torch.quantile(returns.detach().float().flatten(), self.quantiles)
        self.ema.mul_(1 - self.rate).add_(self.rate * q)

    def scale(self) -> Tensor:
        low, high = self.ema
        return torch.clamp(high - low, min=self.max_scale)


@dataclass
class Trajectory:
    """An imagined trajectory, all detached from the world model."""

    feat: Tensor  # (N, H + 1, F) model features of s_0..s_H
    action: Tensor  # (N, H, A) actions a_0..a_{H-1}: one-hot, or the actor's continuous samples
    reward: Tensor  # (N, H) rewards r_1..r_H
    cont: Tensor  # (N, H + 1) continue c_0..c_H
    cond: Tensor | None = None  # (N, cond_dim) actor-critic conditioning, fixed along the trajectory
    # Per-start multiplier of the entropy coefficient (N,): CPP's w_explore(phase) / 0.5.
    entropy_scale: Tensor | None = None


class ActorCritic(nn.Module):
    def __init__(self, feat_dim: int, num_actions: int, cfg: BehaviorConfig, bins: int, continuous: bool = False):
        super().__init__()
        self.cfg, self.continuous = cfg, continuous
        in_dim = feat_dim + cfg.cond_dim
        # A continuous actor outputs a mean and a std input per action dimension.
        self.actor = Head(in_dim, 2 * num_actions if continuous else num_actions, cfg.actor)
        self.critic = Head(in_dim, bins, cfg.critic, zero_init=True)
        self.slow_critic = copy.deepcopy(self.critic).requires_grad_(False)
        self.normalizer = ReturnNormalizer(cfg.return_low, cfg.return_high, cfg.return_rate, cfg.return_max_scale)
        self.register_buffer("bins", symlog_bins(bins), persistent=False)
        self.register_buffer("updates", torch.zeros((), dtype=torch.long))

    def inputs(self, feat: Tensor, cond: Tensor | None) -> Tensor:
        """[f, c]: the conditioning vector (N, C) is broadcast over any time axis of feat."""
        if self.cfg.cond_dim == 0:
            return feat
        assert cond is not None and cond.shape[-1] == self.cfg.cond_dim, "ac_cond required"
        cond = cond.reshape(cond.shape[0], *[1] * (feat.dim() - 2), -1).expand(*feat.shape[:-1], -1)
        return torch.cat([feat, cond], -1)

    def actor_dist(self, x: Tensor) -> OneHotCategorical | BoundedNormal:
        if self.continuous:
            return BoundedNormal(self.actor(x), self.cfg.actor_min_std, self.cfg.actor_max_std)
        return OneHotCategorical(self.actor(x), self.cfg.actor_unimix)

    def critic_dist(self, x: Tensor, slow: bool = False) -> TwoHot:
        return TwoHot((self.slow_critic if slow else self.critic)(x), self.bins)

    # Hooks an extension overrides (LS-Imagine's jumps change discounts, returns and the mask).
    def discount(self, traj: Trajectory) -> Tensor:
        """Per-step discount (N, H) from s_t to s_{t+1}: gamma c_{t+1}."""
        return self.cfg.gamma * traj.cont[:, 1:]

    def returns(self, traj: Trajectory, value: Tensor) -> Tensor:
        return lambda_return(traj.reward, value, self.discount(traj), self.cfg.lam)

    def actor_mask(self, traj: Trajectory) -> Tensor:
        return torch.ones_like(traj.reward)

    def loss(self, traj: Trajectory) -> tuple[Tensor, Tensor, dict[str, Tensor]]:
        """Returns (actor_loss, critic_loss, metrics). Updates the return normaliser."""
        cfg = self.cfg
        n, horizon = traj.reward.shape
        assert traj.feat.shape[:2] == (n, horizon + 1) and traj.action.shape[:2] == (n, horizon)
        x = self.inputs(traj.feat, traj.cond)
        # One critic pass serves both the (detached) values of the return and the critic loss.
        critic_logits = self.critic(x)  # (N, H + 1, bins)
        # The states the actor acts in, copied once for the two networks that read them (an MLP pass
        # over the strided view x[:, :-1] was ~30% slower in a micro-benchmark;
        # docs/experiments/2026-12-14-training-throughput.md).
        x_act = x[:, :-1].contiguous()  # (N, H, D)
        with torch.no_grad():
            value = TwoHot(critic_logits.detach(), self.bins).mean  # (N, H + 1)
            ret = self.returns(traj, value)
            discount = self.discount(traj)
            weight = torch.cumprod(torch.cat([traj.cont[:, :1], discount[:, :-1]], 1), 1)
            self.normalizer.update(ret)
            adv = (ret - value[:, :-1]) / self.normalizer.scale()
            slow_value = self.critic_dist(x_act, slow=True).mean
            eta = cfg.entropy if traj.entropy_scale is None else cfg.entropy * traj.entropy_scale[:, None]

        policy = self.actor_dist(x_act)
        entropy = policy.entropy()
        actor_term = policy.log_prob(traj.action) * adv + eta * entropy
        actor_loss = -(self.actor_mask(traj) * weight * actor_term).mean()

        critic = TwoHot(critic_logits[:, :-1], self.bins)
        critic_loss = -(weight * (critic.log_prob(ret) + cfg.slow_critic_reg * critic.log_prob(slow_value))).mean()

        metrics = {"loss/actor": actor_loss, "loss/critic": critic_loss, "actor/entropy": entropy.mean(),
                   "return/mean": ret.mean(), "return/scale": self.normalizer.scale(),
                   "value/mean": value.mean(), "imagined_reward/mean": traj.reward.mean()}
        return actor_loss, critic_loss, metrics

    @torch.no_grad()
    def update_slow_critic(self) -> None:
        """theta_slow <- (1 - rate) theta_slow + rate theta, every `slow_critic_every` updates."""
        if self.updates % self.cfg.slow_critic_every == 0:
            for slow, fast in zip(self.slow_critic.parameters(), self.critic.parameters()):
                slow.lerp_(fast, self.cfg.slow_critic_rate)
        self.updates += 1
