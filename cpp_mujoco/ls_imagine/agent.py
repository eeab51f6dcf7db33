"""Agent variants behind one factory: `make_agent(agent_name, obs_space, act_space, config)`.

  dreamerv3   the plain core `Agent`; `VariantConfig.ls.intrinsic_head` (off by default for this
              variant) adds the intrinsic-reward head, summed with the extrinsic reward in imagination
              (batches then need "intrinsic")
  ls_imagine  `LSImagineAgent`: affordance channel, long-term branch (`long_term.py`) and mixed
              imagination with the Δ-aware return (`mixed_imagination.py`)

`config` is a core `AgentConfig` (e.g. `preset("cpu")`), taken with default LS-Imagine settings,
or a `VariantConfig(core=..., ls=LSImagineConfig(...))`. The returned agent has the core's
interface (`policy`, `train`, `imagine`, `decode`, `state_dict`, `load_state_dict`); its
`config` is the derived core config (heads and jump action included) and `variant` the
VariantConfig. For ls_imagine, `agent.obs_space` includes the "affordance" key
(`long_term.with_affordance`) when `ls.affordance_channel`.

Training imagination (`LSImagineAgent._imagine_rollout`, mixed_imagination's module docstring):
the B*T posterior starts plus the zoomed posteriors of the batch's zoomed steps (`ls.zoomed_starts`),
mixed imagination with LS-Imagine's stochastic jump rule (`ls.jump_threshold`, `ls.jump_prob`), then
the branched sequences (`ls.branch_sequences`). CPP layers on by subclassing LSImagineAgent: its
`wm_cond` / `ac_cond` / `entropy_scale` batch keys flow through the core's per-trajectory
conditioning unchanged, and `behavior.return_fn` (default `delta_lambda_return`) is replaceable.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Literal

import gymnasium as gym
import torch

from cpp_mujoco.agent.agent import Agent, PolicyState, Rollout
from cpp_mujoco.agent.behavior import ActorCritic
from cpp_mujoco.agent.config import AgentConfig, to_dict
from cpp_mujoco.agent.rssm import Latent
from cpp_mujoco.agent.world_model import WorldModel

from .long_term import (
    REWARD_FIELDS,
    LongTermWorldModel,
    LSImagineConfig,
    with_affordance,
    with_ls_heads,
)
from .mixed_imagination import (
    BATCH_START,
    BRANCH,
    ZOOMED_START,
    LSActorCritic,
    LSTrajectory,
    branch_sequences,
    cat_latents,
    mixed_imagine,
)

Tensor = torch.Tensor


@dataclass(frozen=True)
class VariantConfig:
    """Core config + the LS-Imagine layer's settings. `intrinsic_head` None: on for ls_imagine,
    off for dreamerv3."""

    core: AgentConfig = AgentConfig()
    ls: LSImagineConfig = LSImagineConfig()
    intrinsic_head: bool | None = None


def _variant(agent_name: str, config: AgentConfig | VariantConfig) -> VariantConfig:
    variant = config if isinstance(config, VariantConfig) else VariantConfig(core=config)
    intrinsic = variant.intrinsic_head
    if intrinsic is None:
        intrinsic = agent_name != "dreamerv3"  # ls_imagine and the CPP agents
    ls = dataclasses.replace(variant.ls, intrinsic_head=intrinsic)
    if agent_name == "dreamerv3":
        ls = dataclasses.replace(ls, affordance_channel=False)
    return dataclasses.replace(variant, ls=ls, intrinsic_head=intrinsic)


class DreamerV3Agent(Agent):
    """The core agent; optionally with the intrinsic-reward head (`VariantConfig`)."""

    agent_name = "dreamerv3"

    def __init__(self, obs_space: gym.spaces.Dict, act_space: gym.spaces.Discrete, variant: VariantConfig):
        self.variant = variant
        super().__init__(obs_space, act_space, with_ls_heads(variant.core, variant.ls, long_term=False))

    def state_dict(self) -> dict[str, Any]:
        state = super().state_dict()
        state["variant"] = {"agent": self.agent_name, "ls": to_dict(self.variant.ls)}
        return state

    def load_state_dict(self, state: dict[str, Any], warm_start: bool = False) -> None:
        saved = state.get("variant")
        if saved is not None:
            if saved["agent"] != self.agent_name:
                raise ValueError(f"checkpoint is a {saved['agent']!r} agent, not {self.agent_name!r}")
            diff = sorted(k for k, v in to_dict(self.variant.ls).items()
                          if k not in REWARD_FIELDS and saved["ls"].get(k) != v)
            if diff:
                raise ValueError(f"checkpoint LS-Imagine config differs in {diff}")
        super().load_state_dict(state, warm_start)


class LSImagineAgent(DreamerV3Agent):
    """LS-Imagine: DreamerV3 core + long-term branch + mixed long short-term imagination."""

    agent_name = "ls_imagine"

    def __init__(self, obs_space: gym.spaces.Dict, act_space: gym.spaces.Discrete, variant: VariantConfig):
        self.variant = variant
        if variant.ls.affordance_channel:
            obs_space = with_affordance(obs_space)
        Agent.__init__(self, obs_space, act_space, with_ls_heads(variant.core, variant.ls, long_term=True))

    def build_networks(self, obs_space: gym.spaces.Dict, act_space: gym.spaces.Discrete, config: AgentConfig
                       ) -> tuple[WorldModel, ActorCritic]:
        n = int(act_space.n)
        wm = LongTermWorldModel(obs_space, n, config.world_model, self.variant.ls)
        behavior = LSActorCritic(wm.feat_dim, n, config.behavior, config.world_model.bins,
                                 return_end=self.variant.ls.return_end)
        return wm, behavior

    # -- imagination --------------------------------------------------------------------------
    @torch.no_grad()
    def imagine(self, start: PolicyState | Latent, horizon: int, mode: Literal["sample", "mode"] = "sample",
                wm_cond: Tensor | None = None, ac_cond: Tensor | None = None) -> dict[str, Any]:
        """Mixed imagination from `start` (N, ...) with the training rule (jump_threshold,
        jump_prob; no extra starts, no branches). Returns the core's keys (latent (N, H+1), action,
        reward, cont (N, H)) plus is_jump (N, H) bool, delta, long_return (N, H) and long_latent
        (N, H): s'_t where a step jumped (decode it to see the jump's landing)."""
        latent = start.latent if isinstance(start, PolicyState) else start

        def act(s: Latent) -> Tensor:
            dist = self.behavior.actor_dist(self.behavior.inputs(s.feat(), ac_cond))
            return dist.sample() if mode == "sample" else dist.mode()

        ls = self.variant.ls
        out = mixed_imagine(self.wm, latent, act, horizon, wm_cond, ls.jump_threshold, ls.jump_prob)
        feat = out["latent"].feat()[:, 1:]
        cond = None if wm_cond is None else wm_cond[:, None].expand(-1, horizon, -1)
        out["action"] = self._env_action(out["action"])
        out["reward"] = self.wm.imagined_reward(feat, cond)
        out["cont"] = self.wm.continue_prob(feat, cond)
        return out

    trajectory_cls = LSTrajectory

    def _imagine_rollout(self, start: Latent, act, horizon: int, wm_cond: Tensor | None,
                         ac_cond: Tensor | None, data: dict[str, Tensor]) -> Rollout:
        """LS-Imagine's training imagination (mixed_imagination's module docstring, steps 1-3):
        trajectories [B*T batch starts, R zoomed starts, Y branches], each with its source step."""
        ls = self.variant.ls
        n = start.deter.shape[0]
        source = torch.arange(n, device=start.deter.device)
        zoomed = self.wm.last_zoomed if ls.zoomed_starts else None
        if zoomed is not None:  # the zoomed posteriors of this batch's last `wm.loss`
            rows = zoomed.rows.to(source.device)
            assert rows.shape == zoomed.latent.deter.shape[:1], (rows.shape, zoomed.latent.deter.shape)
            if rows.numel() and not (0 <= int(rows.min()) and int(rows.max()) < n):
                raise ValueError(f"zoomed rows must index the batch's {n} steps, got {rows.min()}..{rows.max()}")
            start = cat_latents([start, zoomed.latent])
            source = torch.cat([source, rows])
        pick = lambda x: None if x is None else x[source]  # noqa: E731  per-trajectory conditioning
        wm_cond, ac_cond = pick(wm_cond), pick(ac_cond)
        out = mixed_imagine(self.wm, start, lambda s: act(s, ac_cond), horizon, wm_cond,
                            ls.jump_threshold, ls.jump_prob)
        m = source.shape[0]
        latent, action = out["latent"], out["action"]
        fields = {k: out[k] for k in ("delta", "long_return", "is_jump")}
        fields["origin"] = torch.where(torch.arange(m, device=source.device) < n, BATCH_START, ZOOMED_START)
        cont0 = data["cont"].reshape(n)[source].float()
        if ls.branch_sequences:
            rows, b_latent, b_action = branch_sequences(
                self.wm, latent, out["indicator"], lambda s, r: act(s, None if ac_cond is None else ac_cond[r]),
                horizon, wm_cond, ls.jump_threshold, ls.jump_prob)
            if b_latent is not None:
                y = rows.shape[0]
                latent, action = cat_latents([latent, b_latent]), torch.cat([action, b_action])
                source = torch.cat([source, source[rows]])
                ones = torch.ones(y, horizon, device=source.device)
                fields = {"delta": torch.cat([fields["delta"], ones]),
                          "long_return": torch.cat([fields["long_return"], torch.zeros_like(ones)]),
                          "is_jump": torch.cat([fields["is_jump"], torch.zeros_like(ones, dtype=torch.bool)]),
                          "origin": torch.cat([fields["origin"], torch.full_like(rows, BRANCH)])}
                cont0 = torch.cat([cont0, torch.ones(y, device=source.device)])  # weights start at 1
        return Rollout(latent, action, source, cont0, fields)


def require_discrete(agent_name: str, act_space: gym.Space) -> None:
    """The LS-Imagine and CPP agents act in the forager tasks' Discrete action space (the jump
    action and the memory context count actions); plain DreamerV3 also takes continuous ones."""
    if not isinstance(act_space, gym.spaces.Discrete):
        raise ValueError(f"the {agent_name} agent needs a Discrete action space, got {act_space}; "
                         "continuous actions train with plain dreamerv3 (no ls_imagine section)")


def make_agent(agent_name: str, obs_space: gym.spaces.Dict, act_space: gym.spaces.Discrete,
               config: AgentConfig | VariantConfig) -> DreamerV3Agent:
    """Build "dreamerv3" or "ls_imagine" (the CPP agents: `cpp_mujoco.cpp.agent.make_cpp_agent`);
    see the module docstring."""
    classes = {cls.agent_name: cls for cls in (DreamerV3Agent, LSImagineAgent)}
    if agent_name not in classes:
        raise ValueError(f"unknown agent {agent_name!r}; expected one of {tuple(classes)}")
    require_discrete(agent_name, act_space)
    return classes[agent_name](obs_space, act_space, _variant(agent_name, config))
