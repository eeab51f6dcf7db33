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

Hooks for CPP (layered on by subclassing LSImagineAgent): `jump_fn(p_jump, p_end, threshold)`
(default `decide_jump`), `jump_threshold(data, n)` (default: `ls.jump_threshold` for every start;
CPP reads θ_t per start from the batch), `behavior.return_fn` (default
`delta_lambda_return`), and the core's `wm_cond` / `ac_cond` batch and policy keys, which flow
through the subclassed world model and behaviour unchanged.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Literal

import gymnasium as gym
import torch

from cpp_mujoco.agent.agent import Agent, PolicyState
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
    JumpFn,
    LSActorCritic,
    LSTrajectory,
    decide_jump,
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
        self.jump_fn: JumpFn = decide_jump
        Agent.__init__(self, obs_space, act_space, with_ls_heads(variant.core, variant.ls, long_term=True))

    def build_networks(self, obs_space: gym.spaces.Dict, act_space: gym.spaces.Discrete, config: AgentConfig
                       ) -> tuple[WorldModel, ActorCritic]:
        n = int(act_space.n)
        wm = LongTermWorldModel(obs_space, n, config.world_model, self.variant.ls)
        behavior = LSActorCritic(wm.feat_dim, n, config.behavior, config.world_model.bins,
                                 return_end=self.variant.ls.return_end)
        return wm, behavior

    # -- hooks --------------------------------------------------------------------------------
    def jump_threshold(self, data: dict[str, Tensor], n: int) -> Tensor | float:
        """The jump threshold of the `n` imagination starts: LS-Imagine's constant."""
        return self.variant.ls.jump_threshold

    # -- imagination --------------------------------------------------------------------------
    @torch.no_grad()
    def imagine(self, start: PolicyState | Latent, horizon: int, mode: Literal["sample", "mode"] = "sample",
                wm_cond: Tensor | None = None, ac_cond: Tensor | None = None,
                threshold: Tensor | float | None = None) -> dict[str, Any]:
        """Mixed imagination from `start` (N, ...). Returns the core's keys (latent (N, H+1),
        action, reward, cont (N, H)) plus is_jump (N, H) bool, delta, long_return (N, H) and
        long_latent (N, H): s'_t where a step jumped (decode it to see the jump's landing)."""
        latent = start.latent if isinstance(start, PolicyState) else start

        def act(s: Latent) -> Tensor:
            dist = self.behavior.actor_dist(self.behavior.inputs(s.feat(), ac_cond))
            return dist.sample() if mode == "sample" else dist.mode()

        threshold = self.variant.ls.jump_threshold if threshold is None else threshold
        out = mixed_imagine(self.wm, latent, act, horizon, wm_cond, threshold, self.jump_fn)
        feat = out["latent"].feat()[:, 1:]
        cond = None if wm_cond is None else wm_cond[:, None].expand(-1, horizon, -1)
        out["action"] = self._env_action(out["action"])
        out["reward"] = self.wm.imagined_reward(feat, cond)
        out["cont"] = self.wm.continue_prob(feat, cond)
        return out

    trajectory_cls = LSTrajectory

    def _imagine_rollout(self, start: Latent, act, horizon: int, wm_cond: Tensor | None,
                         data: dict[str, Tensor]) -> tuple[Latent, Tensor, dict[str, Tensor]]:
        n = start.deter.shape[0]
        out = mixed_imagine(self.wm, start, act, horizon, wm_cond, self.jump_threshold(data, n), self.jump_fn)
        return out["latent"], out["action"], {k: out[k] for k in ("delta", "long_return", "is_jump")}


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
