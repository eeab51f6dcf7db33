"""LS-Imagine's long-term branch of the world model (docs/design.md "Long-term world model"; LS-Imagine, Li et al. 2024).

The world model gets a 13th world-model-only action, the **jump action** (index `act_space.n`,
`RSSMConfig.extra_actions = 1`). From the posterior state s_t of a step, one prior step with the
jump action is the long-term transition s_t -> s'_t; it is trained with the same KL balancing as
the short-term prior towards the posterior of the *zoomed* observation (o'_t, M'_t), encoded by the
same encoder (the posterior reads [h'_t, enc(o'_t, M'_t)]), and the decoder reconstructs the zoomed
observation from f'_t. Extra heads (added by `ls_heads`):

  intrinsic    two-hot, target "intrinsic", on f_t, imagined_reward (summed with the extrinsic reward)
  jump         Bernoulli, target "jump", on f_t, masked by "jump_mask"
  delta        two-hot, target "delta" (Δ), on [f_t, f'_t] of the zoomed rows, masked by "long_mask"
  long_return  two-hot, target "long_return" (G, a discount-weighted *mean*), on [f_t, f'_t] of the
               zoomed rows, masked by "long_mask"

Batch contract additions (arrays (B, T, ...), on top of the core's, see `agent.py`):

  "affordance"       uint8 (B, T, H, W, 1): the affordance map M_t as round(255 M), an observation
                     key; the encoder concatenates it with "rgb" as a 4th image channel and the
                     decoder reconstructs it (it is in the agent's obs space: `with_affordance`)
  "zoom_<key>"       for every image key: the zoomed observation, "zoom_rgb" uint8 (B, T, H, W, 3)
                     and "zoom_affordance" uint8 (B, T, H, W, 1) (M'_t); any values where zoom_mask
                     is 0. Vector keys (inventory) of o'_t are those of o_t.
  "jump"             float (B, T): jump label j_t (1 = jumpy transition from step t)
  "jump_mask"        float/bool (B, T): where the jump label is valid (default: all ones)
  "zoom_mask"        float/bool (B, T): the zoomed rows, LS-Imagine's `is_zoomed`: a zoomed
                     observation was taken and passed the zoomed-score gate (default: "jump");
                     trains the long-term transition, the zoomed reconstruction and the heads on f'_t
  "delta"            float (B, T): Δ_t >= 1, steps the jump spans
  "long_return"      float (B, T): G_t, the discount-weighted mean of (r + r_int) inside the jump
  "long_mask"        float/bool (B, T): zoomed rows whose Δ and G resolved (LS-Imagine's
                     `is_calculated`; default: "zoom_mask"); masks only the Δ and G heads
  "intrinsic"        float (B, T): intrinsic reward received on arriving at obs t
  "zoom_intrinsic"   float (B, T): the intrinsic reward of the zoomed frame (LS-Imagine's
                     `intrinsic_on_zoomed`), the intrinsic head's target on f'_t (with that head)

Masked labels (mask 0) contribute exactly nothing: they are replaced by 0 before the loss (so
NaN placeholders are fine) and their terms are multiplied by 0. The global "loss_mask" of the core
also masks every long-term term.

The B*T ordinary rows and the R zoomed rows form one batch and the loss is its mean
(`LongTermWorldModel.loss`, as LS-Imagine's `WorldModel._train`), w = `long_term_branch_weight`:

  L = (sum_rows L_core + sum_zoomed [w * L_branch + KL-balance(q(z'|h', e') || p(z'|s_t, jump))]) / (B*T + R)
  L_branch = recon(o'_t | f'_t) + sum_heads -ln p(y'_t | f'_t) + long_mask * (-ln p(Δ, G | f_t, f'_t))

The single-state heads on f'_t learn the step's own reward and continue, the zoomed frame's
intrinsic reward, and jump = 0 (a state a jump lands in is not itself a jump start, so imagination
learns not to chain jumps).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Literal

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F

from cpp_mujoco.affordance.score import INTRINSIC_REWARDS, INTRINSIC_SCALE, SIGMA_FRAC
from cpp_mujoco.agent.config import AgentConfig, HeadConfig, MLPConfig
from cpp_mujoco.agent.rssm import Latent, kl_loss
from cpp_mujoco.agent.world_model import WorldModel

Tensor = torch.Tensor

AFFORDANCE_KEY = "affordance"
ZOOM_PREFIX = "zoom_"
LABEL_MASKS = {"jump": "jump_mask", "delta": "long_mask", "long_return": "long_mask"}


@dataclass(frozen=True)
class ZoomedPosterior:
    """The zoomed posteriors s'_t of one batch's zoomed steps, kept for imagination
    (`LongTermWorldModel.last_zoomed`): LS-Imagine's imagination starts from them too."""

    latent: Latent   # (R, ...) detached posterior states of the zoomed observations
    rows: Tensor     # (R,) int64: their steps as flat indices into the batch's B * T steps


# LSImagineConfig fields that set how the affordance observer scores frames and rewards them, not
# the networks: a checkpoint loads under other values (a warm start relabels the replay it carries,
# `ls_imagine.observer.AffordanceObserver.relabel`); a resume still compares them (config_diff).
REWARD_FIELDS = ("affordance_labels", "intrinsic_reward", "intrinsic_scale", "intrinsic_sigma")


@dataclass(frozen=True)
class LSImagineConfig:
    """LS-Imagine's knobs (docs/design.md "LS-Imagine layer"). The network sizes come from the core `AgentConfig`."""

    affordance_channel: bool = True
    """Add the affordance map as a 4th image channel ("affordance" obs key, (H, W, 1) uint8)."""
    intrinsic_head: bool = True
    """Intrinsic-reward head (two-hot, summed in imagination) and the affordance intrinsic reward it
    learns. LS-Imagine and CPP always have it; for dreamerv3 it is the run's choice (false: plain
    DreamerV3, the default on dmc tasks, which have no affordance model)."""
    affordance_labels: str = "reach"
    """Which shipped affordance nets score the frames: "reach" (unet.pt) or "zoom" (virtual zoom-in
    labels; HarvestLog-v0 only; docs/affordance.md)."""
    intrinsic_reward: str = "gated"
    """The intrinsic reward: "gated" (scale * s_t at a new best score of the episode) or "potential"
    (scale * (gamma s_t - s_{t-1}); docs/decisions.md "Potential-based intrinsic reward")."""
    intrinsic_scale: float = INTRINSIC_SCALE
    """The `scale` of the intrinsic reward (both rules above)."""
    intrinsic_sigma: float = SIGMA_FRAC
    """Sigma (fraction of the frame) of the centre weighting of the score the intrinsic reward is
    computed from; zoom, jumps and PACC keep 0.5 (docs/decisions.md "`intrinsic_sigma`")."""
    jump_threshold: float = 0.5
    """Mixed imagination: jump where P_jump * (1 - P_end) > jump_threshold."""
    jump_prob: float = 0.7
    """Stochastic jump (LS-Imagine's configs.yaml `jump_prob`, its models.py `probability_to_bool`):
    an imagined state jumps where P_jump (1 - P_end) > jump_threshold AND a uniform draw (torch's
    global generator) is below jump_prob; the same rule picks where a sequence branches
    (`branch_sequences`). 1: every state past the threshold jumps; 0: no jumps, no branches."""
    zoomed_starts: bool = True
    """Zoomed starts (LS-Imagine's `start_zoomed`): the zoomed posteriors s'_t of the batch's zoomed
    steps (`LongTermWorldModel.last_zoomed`) join the B*T imagination starts, each taking the
    conditioning and c_0 of the step it came from. (LS-Imagine adds them only while jump_prob > 0.)"""
    branch_sequences: bool = True
    """Branched sequences (LS-Imagine's "data augmentation"): after imagining, each sequence whose state
    of highest P_jump (1 - P_end) passes the jump rule branches there once: the long-term
    transition, one ordinary step, then a full horizon of ordinary imagination, which joins the
    actor-critic batch (Δ = 1, G = 0, c_0 = 1, its source sequence's conditioning)."""
    delta_max: float = 64.0
    """Predicted Δ is clamped to [1, delta_max] in imagination; a jump label whose target is not
    reached within delta_max steps expires and is masked (ls_imagine/jump_labels.py)."""
    zoomed_std: float | None = 2.0
    """A zoom becomes a jump label only if the zoomed score beats the frame's by zoomed_std running
    standard deviations of the score (LS-Imagine's gate; CPP's Eq. 12 decision passes it too).
    None: no gate (a centred zoom, or CPP's decision alone, is a jump)."""
    long_term_branch_weight: float = 1.0
    """LS-Imagine's long_term_branch_weight: the zoomed rows' reconstruction and heads (reward,
    continue, intrinsic, jump with target 0, Δ, G) are scaled by it inside the one mean over
    ordinary and zoomed rows (`LongTermWorldModel.loss`); their long-term KL is not."""
    jump_scale: float = 1.0
    """Scale of the jump head's loss (as LS-Imagine's per-head loss_scale)."""
    delta_scale: float = 1.0
    """Scale of the Δ head's loss."""
    long_return_scale: float = 1.0
    """Scale of the G (long_return) head's loss."""
    return_end: Literal["arrival", "start"] = "arrival"
    """Where the continuation enters the Δ-aware return (see mixed_imagination.delta_lambda_return):
    "arrival" (the core's convention, reduces to `lambda_return`) or "start" (the literal
    (1 - e_t) outer factor)."""

    def __post_init__(self):
        if self.intrinsic_reward not in INTRINSIC_REWARDS:
            raise ValueError(f"unknown ls_imagine.intrinsic_reward {self.intrinsic_reward!r}; "
                             f"valid: {', '.join(INTRINSIC_REWARDS)}")
        if not self.intrinsic_scale >= 0:
            raise ValueError(f"ls_imagine.intrinsic_scale must be >= 0, got {self.intrinsic_scale}")
        if not self.intrinsic_sigma > 0:
            raise ValueError(f"ls_imagine.intrinsic_sigma must be > 0, got {self.intrinsic_sigma}")
        if not 0.0 <= self.jump_prob <= 1.0:
            raise ValueError(f"ls_imagine.jump_prob must be in [0, 1], got {self.jump_prob}")
        if not self.long_term_branch_weight >= 0:
            raise ValueError(f"ls_imagine.long_term_branch_weight must be >= 0, got {self.long_term_branch_weight}")


def ls_heads(mlp: MLPConfig, ls: LSImagineConfig, long_term: bool = True) -> tuple[HeadConfig, ...]:
    """The extra heads: intrinsic (if enabled) and, with `long_term`, jump, delta and long_return."""
    heads: list[HeadConfig] = []
    if ls.intrinsic_head:
        heads.append(HeadConfig("intrinsic", "twohot", target="intrinsic", mlp=mlp, imagined_reward=True,
                                zero_init=True))
    if long_term:
        heads += [
            HeadConfig("jump", "bernoulli", target="jump", mlp=mlp, mask="jump_mask", scale=ls.jump_scale),
            HeadConfig("delta", "twohot", target="delta", mlp=mlp, mask="long_mask", input_features=2,
                       scale=ls.delta_scale),
            HeadConfig("long_return", "twohot", target="long_return", mlp=mlp, mask="long_mask",
                       input_features=2, scale=ls.long_return_scale, zero_init=True),
        ]
    return tuple(heads)


def with_ls_heads(config: AgentConfig, ls: LSImagineConfig, long_term: bool = True) -> AgentConfig:
    """Core config + the LS heads (and the jump action when `long_term`). Idempotent."""
    wm = config.world_model
    mlp = next((h.mlp for h in wm.heads if h.name == "reward"), wm.decoder_mlp)
    names = {h.name for h in wm.heads}
    heads = wm.heads + tuple(h for h in ls_heads(mlp, ls, long_term) if h.name not in names)
    rssm = wm.rssm
    if long_term and rssm.extra_actions < 1:
        rssm = dataclasses.replace(rssm, extra_actions=1)
    return dataclasses.replace(config, world_model=dataclasses.replace(wm, heads=heads, rssm=rssm))


def with_affordance(obs_space: gym.spaces.Dict, key: str = AFFORDANCE_KEY) -> gym.spaces.Dict:
    """The obs space with an affordance channel (H, W, 1) uint8 beside the first image key."""
    if key in obs_space.spaces:
        return obs_space
    image = [k for k, s in obs_space.spaces.items() if len(s.shape) == 3]
    assert image, "the affordance channel needs an image observation"
    h, w = obs_space[image[0]].shape[:2]
    spaces = dict(obs_space.spaces)
    spaces[key] = gym.spaces.Box(0, 255, (h, w, 1), np.uint8)
    return gym.spaces.Dict(spaces)


def affordance_channel(m: np.ndarray) -> np.ndarray:
    """Affordance map(s) (..., H, W) float in [0, 1] -> (..., H, W, 1) uint8 (round(255 M))."""
    return np.clip(np.rint(np.asarray(m, np.float64) * 255.0), 0, 255).astype(np.uint8)[..., None]


class LongTermWorldModel(WorldModel):
    """WorldModel + the long-term (jump) transition, its zoomed-observation posterior and the
    jump / Δ / G heads. `wm_cond` conditioning works as in the core: the long-term prior step and
    the decoder see it, and `conditioned` heads get it appended."""

    def __init__(self, obs_space: gym.spaces.Dict, num_actions: int, cfg, ls: LSImagineConfig):
        super().__init__(obs_space, num_actions, cfg)
        assert cfg.rssm.extra_actions >= 1, "the long-term branch needs the jump action (extra_actions >= 1)"
        for name in ("jump", "delta", "long_return", "cont"):
            assert name in self.head_cfgs, f"LongTermWorldModel needs a {name!r} head (see ls_heads)"
        self.ls = ls
        self.jump_action = num_actions  # the first world-model-only action
        # The zoomed posteriors of the last `loss` call (None: that batch had no zoomed step).
        self.last_zoomed: ZoomedPosterior | None = None

    # -- inputs -------------------------------------------------------------------------------
    def preprocess(self, obs: dict[str, Tensor]) -> dict[str, Tensor]:
        out = super().preprocess(obs)
        for k in self.image_keys:
            zk = ZOOM_PREFIX + k
            if zk in obs:
                out[zk] = obs[zk].movedim(-1, -3).float() / 255.0 - 0.5
        return out

    def zoom_data(self, data: dict[str, Tensor]) -> dict[str, Tensor]:
        """The zoomed observation under the encoder's keys (vector keys are those of o_t)."""
        zoom = {k: data[ZOOM_PREFIX + k] for k in self.image_keys}
        zoom.update({k: data[k] for k in self.vector_keys})
        return zoom

    def jump_onehot(self, batch: int, device=None) -> Tensor:
        index = torch.full((batch,), self.jump_action, dtype=torch.long, device=device)
        return F.one_hot(index, self.rssm.action_dim).float()

    def latent_from_feat(self, feat: Tensor) -> Latent:
        """(N, F) features -> a Latent usable as the previous state of `img_step` (logits unset)."""
        deter, stoch = feat.split([self.rssm.cfg.deter, self.rssm.stoch_dim], -1)
        stoch = stoch.reshape(*stoch.shape[:-1], self.rssm.cfg.stoch, self.rssm.cfg.classes)
        return Latent(deter, stoch, stoch)

    # -- the long-term transition ----------------------------------------------------------------
    def long_step(self, state: Latent, cond: Tensor | None = None, sample: bool = True) -> Latent:
        """Imagined long-term transition: one prior step from `state` (N, ...) with the jump action."""
        return self.rssm.img_step(state, self.jump_onehot(state.deter.shape[0], state.deter.device), cond, sample)

    def long_term(self, feat: Tensor, data: dict[str, Tensor], rows: Tensor | None = None
                  ) -> tuple[Latent, Latent]:
        """Training branch on posterior features (B, T, F): returns (zoomed posterior, jump prior)
        with leading dims (B, T), or (R,) when `rows` (indices into the flattened B*T steps) picks
        the steps to run it on."""
        batch, steps = feat.shape[:2]

        def pick(x: Tensor) -> Tensor:
            x = x.reshape(batch * steps, *x.shape[2:])
            return x if rows is None else x[rows]

        prev = self.latent_from_feat(pick(feat))
        n = prev.deter.shape[0]
        embed = self.encode({k: pick(v) for k, v in self.zoom_data(data).items()})
        cond = data.get("wm_cond")
        cond = None if cond is None else pick(cond).float()
        first = torch.zeros(n, dtype=torch.bool, device=feat.device)
        post, prior = self.rssm.obs_step(prev, self.jump_onehot(n, feat.device), embed, first, cond)
        if rows is not None:
            return post, prior
        unflat = lambda x: x.reshape(batch, steps, *x.shape[1:])  # noqa: E731
        return post.map(unflat), prior.map(unflat)

    # -- predictions --------------------------------------------------------------------------
    def _pair(self, name: str, feat: Tensor, feat_long: Tensor, cond: Tensor | None) -> Tensor:
        return self.head_input(name, torch.cat([feat, feat_long], -1), cond)

    def jump_prob(self, feat: Tensor, cond: Tensor | None = None) -> Tensor:
        """P_jump of the jump head; (*L, F) -> (*L,)."""
        return self.head_dist("jump", self.head_input("jump", feat, cond)).mean

    def delta_pred(self, feat: Tensor, feat_long: Tensor, cond: Tensor | None = None) -> Tensor:
        """Predicted Δ from [f_t, f'_t]; (*L, F) x 2 -> (*L,), clamped to [1, delta_max]."""
        delta = self.head_dist("delta", self._pair("delta", feat, feat_long, cond)).mean
        return delta.clamp(1.0, self.ls.delta_max)

    def long_return_pred(self, feat: Tensor, feat_long: Tensor, cond: Tensor | None = None) -> Tensor:
        """Predicted G (a discount-weighted mean) from [f_t, f'_t]; (*L,)."""
        return self.head_dist("long_return", self._pair("long_return", feat, feat_long, cond)).mean

    # -- training -----------------------------------------------------------------------------
    def head_inputs(self, feat: Tensor, data: dict[str, Tensor]) -> dict[str, Tensor]:
        """The ordinary rows train the single-state heads only: Δ and G read [f_t, f'_t] and are
        trained on the zoomed rows (`_zoomed_rows_loss`), as in LS-Imagine."""
        cond = data.get("wm_cond")
        return {name: self.head_input(name, feat, cond) for name in self.heads
                if self.head_cfgs[name].input_features == 1}

    def _masks(self, data: dict[str, Tensor]) -> dict[str, Tensor]:
        """Label masks (defaults documented in the module docstring), float (B, T). Δ and G are read
        on zoomed rows only, so long_mask is taken within zoom_mask."""
        ones = torch.ones_like(data["reward"], dtype=torch.float32)
        jump_mask = data["jump_mask"].float() if "jump_mask" in data else ones
        zoom_mask = data["zoom_mask"].float() if "zoom_mask" in data else data["jump"].float() * jump_mask
        long_mask = data["long_mask"].float() if "long_mask" in data else zoom_mask
        return {"jump_mask": jump_mask, "zoom_mask": zoom_mask, "long_mask": long_mask * zoom_mask}

    def _zoomed_rows_loss(self, feat: Tensor, data: dict[str, Tensor], rows: Tensor,
                          metrics: dict[str, Tensor]) -> tuple[Tensor, Tensor]:
        """LS-Imagine's long-term branch on the zoomed rows (R of the B*T steps): the jump transition
        s_t -> s'_t trained towards the posterior of (o'_t, M'_t), the reconstruction of o'_t, the
        single-state heads on f'_t (reward, continue with the step's targets, intrinsic towards
        "zoom_intrinsic", jump towards 0) and Δ, G on [f_t, f'_t] where long_mask is set.
        Returns per-row (R,) tensors: (branch terms, long KL); metrics get their means."""
        post_long, prior_long = self.long_term(feat, data, rows)
        self.last_zoomed = ZoomedPosterior(post_long.map(lambda x: x.detach()), rows)
        feat_long = post_long.feat()
        n = rows.shape[0]
        pick = lambda x: x.reshape(-1, *x.shape[2:])[rows]  # noqa: E731  (B, T, ...) -> (R, ...)
        cond = None if data.get("wm_cond") is None else pick(data["wm_cond"]).float()

        kl, parts = kl_loss(post_long, prior_long, self.cfg.free_nats, self.cfg.dyn_scale, self.cfg.rep_scale)
        metrics["loss/long_kl"] = kl.mean()
        metrics["long/dyn_kl"] = parts["dyn_kl"].mean()
        metrics["long/rep_kl"] = parts["rep_kl"].mean()

        zoom = {k: pick(v) for k, v in self.zoom_data(data).items()}
        recon = sum(-d.log_prob(zoom[k]) for k, d in self.decode(feat_long, cond).items())
        metrics["loss/zoom_recon"] = recon.mean()
        terms = self.cfg.recon_scale * recon

        long_mask = pick(data["long_mask"])
        targets = {"jump": torch.zeros(n, device=feat.device), "intrinsic": pick(data["zoom_intrinsic"])
                   if "intrinsic" in self.heads else None}
        for name, h in self.head_cfgs.items():
            if h.input_features == 2:   # Δ, G: [f_t, f'_t], where the label resolved
                x = self._pair(name, pick(feat), feat_long, cond)
                nll = -self.head_dist(name, x).log_prob(pick(data[h.target])) * long_mask
                metrics[f"loss/{name}"] = nll.sum() / long_mask.sum().clamp(min=1.0)
            else:
                target = targets.get(name)
                target = pick(data[h.target]) if target is None else target
                nll = -self.head_dist(name, self.head_input(name, feat_long, cond)).log_prob(target)
                metrics[f"loss/zoom_{name}"] = nll.mean()
            terms = terms + h.scale * nll
        assert terms.shape == (n,) and kl.shape == (n,), (terms.shape, kl.shape)
        return terms, kl

    def loss(self, data: dict[str, Tensor]) -> tuple[Tensor, Latent, dict[str, Tensor]]:
        """The world-model loss as LS-Imagine weighs it: the B*T ordinary rows and the R zoomed rows
        form one batch of B*T + R rows and the loss is its mean, with the zoomed rows' branch terms
        (not their KL) scaled by `long_term_branch_weight`:

            L = (sum_rows L_core + sum_zoomed (w * L_branch + L_long_kl)) / (B*T + R)

        (LS-Imagine's `WorldModel._train`: `torch.cat((scaled_img, scaled_jmp * w))` plus the
        concatenated KL, then one mean). A zoomed row weighs like an ordinary one."""
        required = ("jump", "delta", "long_return") + (("intrinsic", "zoom_intrinsic") if "intrinsic" in self.heads else ())
        for key in required:
            assert key in data, f"ls_imagine batches need {key!r} (see cpp_mujoco.ls_imagine.long_term)"
        data = dict(data)
        data.update(self._masks(data))
        for key, mask_key in LABEL_MASKS.items():  # masked labels -> 0, so NaN placeholders are harmless
            data[key] = torch.where(data[mask_key] > 0, data[key].float(), torch.zeros_like(data[key].float()))

        core, post, metrics = super().loss(data)
        row_weight = data["loss_mask"].float() if "loss_mask" in data else torch.ones_like(data["zoom_mask"])
        n_rows = row_weight.sum()
        rows = torch.nonzero((data["zoom_mask"] * row_weight).reshape(-1) > 0).squeeze(-1)
        self.last_zoomed = None
        w = self.ls.long_term_branch_weight
        zoomed = core.new_zeros(())
        if rows.numel():
            terms, kl = self._zoomed_rows_loss(post.feat(), data, rows, metrics)
            zoomed = (w * terms + kl).sum()
        n_zoomed = float(rows.numel())
        total = (n_rows * core + zoomed) / (n_rows + n_zoomed)
        # The rows' shares of the total, for reading the per-term means above as parts of it.
        metrics["weight/ordinary"] = n_rows / (n_rows + n_zoomed)
        metrics["weight/zoomed"] = core.new_tensor(n_zoomed) / (n_rows + n_zoomed)
        metrics["long/fraction"] = core.new_tensor(n_zoomed) / n_rows.clamp(min=1.0)
        metrics["long/resolved_fraction"] = (data["long_mask"] * row_weight).sum() / n_rows.clamp(min=1.0)
        metrics["loss/world_model"] = total
        return total, post, metrics
