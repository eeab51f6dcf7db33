"""LS-Imagine's mixed long short-term imagination and the Δ-aware lambda return
(docs/design.md "Mixed imagination and the Δ-aware return").

Imagination for training (`parts.LSImagination.rollout`), vectorised over the starts, no
per-sample Python loops; every random draw comes from torch's global generator:

 1. Starts: the B*T posterior states of the batch and, with `zoomed_starts`, the R zoomed posteriors
    s'_t of its zoomed steps (`LongTermWorldModel.last_zoomed`); each start takes its conditioning
    (wm_cond, ac_cond, entropy_scale) and c_0 from the batch step it came from.
 2. Mixed imagination (`mixed_imagine`) from the N = B*T + R starts. At imagined step t with state s_t:

      I_t    = P_jump (1 - P_end)      P_jump = jump head(f_t), P_end = 1 - continue head(f_t)
      jump_t = jump_rule(I_t): I_t > jump_threshold (0.5) and u_t < jump_prob (0.7), u_t ~ U[0, 1)
      s'_t   = long-term prior step from s_t with the jump action         (where jump_t)
      a_t    ~ pi(. | s'_t if jump_t else s_t)
      s_{t+1} = prior step (s'_t if jump_t else s_t, a_t)     a jump = long-term transition + one ordinary step
      Δ_t = delta head([f_t, f'_t]) where jump_t, else 1;  G_t = long_return head([f_t, f'_t]) where jump_t, else 0

 3. Branched sequences (`branch_sequences`, switched by the config field of that name; LS-Imagine's
    "data augmentation"): per sequence, its state s_k of highest I over s_0..s_H; where jump_rule(I_k)
    holds (a fresh draw), a branch starts there: the long-term transition s_k -> s'_k, one ordinary
    step, then H ordinary steps (no jumps). The Y branches join the batch as ordinary trajectories
    (Δ = 1, G = 0, no jump steps) with c_0 = 1 (LS-Imagine's trajectory weights start at 1) and
    their source sequence's conditioning. Each sequence branches at most once.

Trajectories are ordered [B*T batch starts, R zoomed starts, Y branches] (`LSTrajectory.origin`).

Δ-aware lambda return (docs/design.md "Mixed imagination and the Δ-aware return", after LS-Imagine's
Eq. for jumpy imagination), with rewards r_{t+1} (extrinsic + intrinsic heads at s_{t+1}), values v_t,
continues c_t (c_0 the real step's) and R_H = v_H:

  Ĝ_t = G_t * sum_{k=0}^{Δ_t - 2} gamma^k = G_t (1 - gamma^(Δ_t - 1)) / (1 - gamma)   (G: mean -> sum)

  "start"   (the literal form, e_t = 1 - c_t the end flag of s_t):
      R_t = (1 - e_t) [gamma^(Δ_t - 1) r_{t+1} + Ĝ_t + gamma^(Δ_t) ((1 - lam) v_{t+1} + lam R_{t+1})]
  "arrival" (default; the core's convention, where a state's own end flag is carried by the loss
             weights w_t and the bootstrap of s_{t+1} is gated by its continue c_{t+1}):
      R_t = gamma^(Δ_t - 1) r_{t+1} + Ĝ_t + gamma^(Δ_t) c_{t+1} ((1 - lam) v_{t+1} + lam R_{t+1})

With no jumps (Δ = 1, G = 0) "arrival" is exactly `behavior.lambda_return` with discount
gamma c_{t+1}, and both forms agree when nothing ends (c = 1).

Behaviour loss (`LSActorCritic`): the core's REINFORCE actor and two-hot critic, with per-step
discounts gamma^(Δ_t) c_{t+1} in the trajectory weights w_t = c_0 prod_{k<t} gamma^(Δ_k) c_{k+1}, and
the actor term (log-prob and entropy) masked at jump steps (their action was taken from s'_t, not s_t).
The critic learns at every step.

The return is replaceable for CPP (`LSActorCritic.return_fn`); CPP imagines with the jump rule
above (docs/decisions.md "CPP imagines with LS-Imagine's jump rule, not θ_t").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import torch

from cpp_mujoco.agent.behavior import ActorCritic, Trajectory
from cpp_mujoco.agent.rssm import Latent

Tensor = torch.Tensor


def geometric_sum(gamma: float, n: Tensor) -> Tensor:
    """sum_{k=0}^{n-1} gamma^k for real n >= 0 (0 at n = 0; n at gamma = 1)."""
    if abs(1.0 - gamma) < 1e-12:
        return n
    return (1.0 - gamma ** n) / (1.0 - gamma)


def delta_lambda_return(reward: Tensor, value: Tensor, cont: Tensor, delta: Tensor, long_return: Tensor,
                        gamma: float, lam: float, end: str = "arrival") -> Tensor:
    """Δ-aware TD(lambda) returns R_0..R_{H-1} (module docstring;
    docs/design.md "Mixed imagination and the Δ-aware return").

    reward (N, H): r_1..r_H; value (N, H + 1): v_0..v_H; cont (N, H + 1): c_0..c_H;
    delta (N, H): Δ_0..Δ_{H-1} (1 for ordinary steps); long_return (N, H): G_0..G_{H-1} as
    discount-weighted means (0 for ordinary steps). Returns (N, H)."""
    n, horizon = reward.shape
    assert value.shape == (n, horizon + 1) and cont.shape == (n, horizon + 1)
    assert delta.shape == reward.shape and long_return.shape == reward.shape
    assert end in ("arrival", "start"), end
    g_sum = long_return * geometric_sum(gamma, delta - 1.0)
    immediate = gamma ** (delta - 1.0) * reward + g_sum
    boot = gamma ** delta
    returns = [value[:, -1]]
    for t in reversed(range(horizon)):
        nxt = (1 - lam) * value[:, t + 1] + lam * returns[-1]
        if end == "arrival":
            returns.append(immediate[:, t] + boot[:, t] * cont[:, t + 1] * nxt)
        else:
            returns.append(cont[:, t] * (immediate[:, t] + boot[:, t] * nxt))
    return torch.stack(returns[::-1][:-1], 1)


def jump_rule(indicator: Tensor, threshold: float = 0.5, jump_prob: float = 1.0) -> Tensor:
    """LS-Imagine's stochastic jump rule on the jump indicator I = P_jump (1 - P_end): I > threshold
    and a uniform draw below jump_prob (one draw per element, torch's global generator). 1 makes it
    deterministic, 0 never jumps. (...) -> bool (...)."""
    return (indicator > threshold) & (torch.rand_like(indicator) < jump_prob)


def decide_jump(p_jump: Tensor, p_end: Tensor, threshold: float = 0.5, jump_prob: float = 1.0) -> Tensor:
    """The jump decision of an imagined state: `jump_rule` on P_jump (1 - P_end); (N,) -> bool (N,)."""
    return jump_rule(p_jump * (1.0 - p_end), threshold, jump_prob)


def where_latent(cond: Tensor, a: Latent, b: Latent) -> Latent:
    """Per-row select between two latents (N, ...): a where cond (N,) else b."""
    return Latent(*(torch.where(cond.reshape(-1, *[1] * (x.dim() - 1)), x, y) for x, y in zip(a, b)))


def cat_latents(latents: list[Latent]) -> Latent:
    """Latents (N_i, ...) concatenated along the leading axis."""
    return Latent(*(torch.cat(xs, 0) for xs in zip(*latents)))


def mixed_imagine(wm, start: Latent, policy: Callable[[Latent], Tensor], horizon: int,
                  cond: Tensor | None = None, threshold: float = 0.5,
                  jump_prob: float = 1.0) -> dict[str, Tensor | Latent]:
    """Mixed long short-term imagination from `start` (N, ...) with a `LongTermWorldModel` (module
    docstring, step 2): each step jumps where `decide_jump(P_jump, P_end, threshold, jump_prob)`.

    policy(s) -> one-hot env action (N, A). Returns states (N, H + 1) with s_0 = start, actions
    (N, H, A), is_jump bool (N, H), the jump indicator I_t = P_jump (1 - P_end) of s_0..s_{H-1}
    (N, H), delta (N, H), long_return (N, H) and the long-term states s'_t (N, H) (equal to s_t
    where no jump)."""
    states, actions, jumps, indicators, deltas, gs, longs = [start], [], [], [], [], [], []
    n = start.deter.shape[0]
    for _ in range(horizon):
        s = states[-1]
        feat = s.feat()
        p_jump, cont = wm.jump_prob(feat, cond), wm.continue_prob(feat, cond)
        jump = decide_jump(p_jump, 1.0 - cont, threshold, jump_prob).reshape(n)
        indicator = (p_jump * cont).reshape(n)   # as `branch_sequences` ranks the states
        ones = torch.ones(n, device=feat.device)
        if bool(jump.any()):
            s_long = wm.long_step(s, cond)
            feat_long = s_long.feat()
            delta = torch.where(jump, wm.delta_pred(feat, feat_long, cond), ones)
            g = torch.where(jump, wm.long_return_pred(feat, feat_long, cond), torch.zeros_like(ones))
            src = where_latent(jump, s_long, s)
        else:  # nothing jumps: skip the long branch (same result, less compute)
            delta, g, src = ones, torch.zeros_like(ones), s
        action = policy(src)
        states.append(wm.rssm.img_step(src, wm.pad_action(action), cond))
        actions.append(action)
        jumps.append(jump)
        indicators.append(indicator)
        deltas.append(delta)
        gs.append(g)
        longs.append(src)
    return {"latent": Latent.stack(states), "action": torch.stack(actions, 1), "is_jump": torch.stack(jumps, 1),
            "indicator": torch.stack(indicators, 1), "delta": torch.stack(deltas, 1), "long_return": torch.stack(gs, 1), "long_latent": Latent.stack(longs)}


def branch_sequences(wm, latent: Latent, indicator: Tensor, policy: Callable[[Latent, Tensor], Tensor],
                     horizon: int, cond: Tensor | None = None, threshold: float = 0.5, jump_prob: float = 1.0
                     ) -> tuple[Tensor, Latent | None, Tensor | None]:
    """LS-Imagine's branched sequences (module docstring, step 3) from imagined sequences `latent`
    (N, L, ...) with their wm conditioning `cond` (N, C) or None; `indicator` (N, L - 1) is the
    jump indicator `mixed_imagine` computed for all but the last state, which is computed here.

    Per sequence: k = argmax_k I_k over its L states (I = P_jump (1 - P_end)); it branches where
    `jump_rule(I_k, threshold, jump_prob)` holds. A branch is the long-term transition s_k -> s'_k,
    one ordinary step with a ~ pi(. | s'_k), then `horizon` ordinary steps. policy(s, rows) -> one-hot
    action for states s (Y, ...) of the source sequences `rows` (Y,). Returns (rows (Y,) int64, the
    branches' states (Y, horizon + 1, ...), actions (Y, horizon, A)); (empty rows, None, None) when
    no sequence branches."""
    n, length = latent.deter.shape[:2]
    assert indicator.shape == (n, length - 1), indicator.shape
    last = latent.map(lambda x: x[:, -1]).feat()
    indicator = torch.cat([indicator, (wm.jump_prob(last, cond) * wm.continue_prob(last, cond))[:, None]], 1)
    best, at = indicator.max(1)  # (N,): each sequence's highest indicator and its step
    rows = torch.nonzero(jump_rule(best, threshold, jump_prob)).squeeze(-1)
    if rows.numel() == 0:
        return rows, None, None
    state = latent.map(lambda x: x[rows, at[rows]])  # (Y, ...): s_k of each branching sequence
    cond = None if cond is None else cond[rows]
    act = lambda s: policy(s, rows)  # noqa: E731
    landed = wm.long_step(state, cond)
    first = wm.rssm.img_step(landed, wm.pad_action(act(landed)), cond)
    states, actions = wm.imagine(first, act, horizon, cond)
    assert states.deter.shape[:2] == (rows.shape[0], horizon + 1), states.deter.shape
    return rows, states, actions


ReturnFn = Callable[..., Tensor]

# Where an imagined trajectory starts (`LSTrajectory.origin`).
BATCH_START, ZOOMED_START, BRANCH = 0, 1, 2


@dataclass
class LSTrajectory(Trajectory):
    """An imagined mixed trajectory: the core's fields plus per-step jump bookkeeping (N, H)."""

    delta: Tensor | None = None  # Δ_t, 1 for ordinary steps
    long_return: Tensor | None = None  # G_t (mean), 0 for ordinary steps
    is_jump: Tensor | None = None  # bool
    origin: Tensor | None = None  # (N,) int64: BATCH_START, ZOOMED_START or BRANCH; None: all BATCH_START


class LSActorCritic(ActorCritic):
    """ActorCritic with the Δ-aware return, γ^Δ trajectory weights and jump-step actor masking."""

    def __init__(self, feat_dim: int, num_actions: int, cfg, bins: int, return_end: str = "arrival"):
        super().__init__(feat_dim, num_actions, cfg, bins)
        self.return_end = return_end
        self.return_fn: ReturnFn = delta_lambda_return

    @staticmethod
    def _jumps(traj: Trajectory) -> tuple[Tensor, Tensor, Tensor]:
        """(Δ, G, is_jump) of a trajectory; an ordinary Trajectory has Δ = 1, G = 0, no jumps."""
        ones = torch.ones_like(traj.reward)
        delta = getattr(traj, "delta", None)
        g = getattr(traj, "long_return", None)
        is_jump = getattr(traj, "is_jump", None)
        return (ones if delta is None else delta, torch.zeros_like(ones) if g is None else g,
                torch.zeros_like(ones, dtype=torch.bool) if is_jump is None else is_jump.bool())

    def discount(self, traj: Trajectory) -> Tensor:
        """gamma^(Δ_t) c_{t+1}: a jump covers Δ_t env steps."""
        delta, _, _ = self._jumps(traj)
        return self.cfg.gamma ** delta * traj.cont[:, 1:]

    def returns(self, traj: Trajectory, value: Tensor) -> Tensor:
        delta, g, _ = self._jumps(traj)
        return self.return_fn(traj.reward, value, traj.cont, delta, g, self.cfg.gamma, self.cfg.lam,
                              end=self.return_end)

    def actor_mask(self, traj: Trajectory) -> Tensor:
        """Jump steps' actions were taken from s'_t, not s_t: no actor gradient there."""
        return (~self._jumps(traj)[2]).float()

    def loss(self, traj: Trajectory) -> tuple[Tensor, Tensor, dict[str, Tensor]]:
        actor_loss, critic_loss, metrics = super().loss(traj)
        delta, _, is_jump = self._jumps(traj)
        origin = getattr(traj, "origin", None)
        if origin is None:
            origin = torch.full(is_jump.shape[:1], BATCH_START, dtype=torch.long, device=is_jump.device)
        mixed = origin != BRANCH  # branches never jump: the rate is over the mixed sequences' steps
        metrics["imagine/jump_rate"] = is_jump[mixed].float().mean()
        metrics["imagine/delta_mean"] = delta[is_jump].mean() if bool(is_jump.any()) else torch.ones(())
        metrics["imagine/zoomed_starts"] = (origin == ZOOMED_START).sum().float()
        metrics["imagine/branches"] = (origin == BRANCH).sum().float()
        return actor_loss, critic_loss, metrics
