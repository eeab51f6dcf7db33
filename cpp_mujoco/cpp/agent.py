"""CPP agent: LS-Imagine + the cognition stack's conditioning (docs/design.md "Phase and memory conditioning").

`CPPAgent(LSImagineAgent)` adds, on top of the long short-term imagination agent:

  * Eq. 11, phase-conditioned world model: the phase one-hot φ_t (3 dims) is the core's
    `wm_cond` (`RSSMConfig.cond_dim = 3`). It enters the RSSM prior, the decoder and every head
    marked `conditioned` (reward and intrinsic reward here).
  * Eq. 14, memory- and phase-aware actor and critic: `ac_cond = [φ_t, c_t]`
    (`BehaviorConfig.cond_dim = 3 + context_dim`), with c_t the DMIS context vector of
    `cpp_mujoco.cpp`: a pooled read of the retrieved and working memories of fixed size
    `context_dim(A) = 2A + 8` (32 for 12 actions, at every preset; docs/cpp.md).
    The core holds ac_cond fixed along each imagined trajectory.
  * Eq. 2's η(φ): w_explore(φ)/0.5 multiplies the actor's entropy coefficient, per imagination
    start, from the batch key "entropy_scale" (B, T), which the core gathers per trajectory into
    `Trajectory.entropy_scale` (N,) (zoomed starts and branches take their source step's).
  * Eq. 12 belongs to data collection (the cognition observer's jump flag at θ_t, from which the
    jump labels are built). Imagination jumps by LS-Imagine's rule and threshold
    (`ls_imagine.jump_threshold`, 0.5, and `ls_imagine.jump_prob`): the jump head already learned
    from labels gated by θ_t, so thresholding it at θ_t again would count θ twice
    (docs/decisions.md "CPP imagines with LS-Imagine's jump rule, not θ_t"). θ_t stays in replay
    (`THETA_KEY`) for the viewer and the diagnostics.

`embed_dim` (the size of the cognition features, the encoder's embedding) is known once the
world model is built.
`policy` defaults to `predict=True`: the cognition observer needs the prior's ô_t and r̂_t.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym
import torch

from cpp_mujoco.agent.agent import Agent
from cpp_mujoco.agent.behavior import ActorCritic
from cpp_mujoco.agent.config import AgentConfig
from cpp_mujoco.agent.world_model import WorldModel
from cpp_mujoco.cpp.memory import context_dim
from cpp_mujoco.cpp.stack import CPP_AGENTS
from cpp_mujoco.ls_imagine.agent import LSImagineAgent, VariantConfig, _variant, require_discrete
from cpp_mujoco.ls_imagine.long_term import (
    LongTermWorldModel,
    with_affordance,
    with_ls_heads,
)
from cpp_mujoco.ls_imagine.mixed_imagination import LSActorCritic

Tensor = torch.Tensor
PHASE_DIM = 3  # explore / approach / complete (Eq. 16)
CONDITIONED_HEADS = ("reward", "intrinsic")
THETA_KEY = "theta"  # replay key of θ_t, written by the cognition observer (viewer, diagnostics)


def cpp_core_config(config: AgentConfig, num_actions: int) -> AgentConfig:
    """Eq. 11: wm_cond = φ (3 dims) into the prior and decoder; reward heads conditioned.
    Eq. 14: ac_cond = [φ, c] (3 + context_dim(A) dims) into the actor and critic."""
    wm = config.world_model
    heads = tuple(dataclasses.replace(h, conditioned=True) if h.name in CONDITIONED_HEADS else h
                  for h in wm.heads)
    rssm = dataclasses.replace(wm.rssm, cond_dim=PHASE_DIM)
    behavior = dataclasses.replace(config.behavior, cond_dim=PHASE_DIM + context_dim(num_actions))
    return dataclasses.replace(config, world_model=dataclasses.replace(wm, heads=heads, rssm=rssm),
                               behavior=behavior)


class CPPAgent(LSImagineAgent):
    """LS-Imagine with phase-conditioned world model (Eq. 11), phase- and memory-aware
    actor-critic (Eq. 14) and phase-scaled exploration (Eq. 2)."""

    agent_name = "cpp"

    def __init__(self, obs_space: gym.spaces.Dict, act_space: gym.spaces.Discrete, variant: VariantConfig,
                 agent_name: str = "cpp"):
        self.agent_name = agent_name
        self.variant = variant
        if variant.ls.affordance_channel:
            obs_space = with_affordance(obs_space)
        self.context_dim = context_dim(int(act_space.n))
        config = cpp_core_config(with_ls_heads(variant.core, variant.ls, long_term=True), int(act_space.n))
        Agent.__init__(self, obs_space, act_space, config)

    def build_networks(self, obs_space: gym.spaces.Dict, act_space: gym.spaces.Discrete, config: AgentConfig
                       ) -> tuple[WorldModel, ActorCritic]:
        n = int(act_space.n)
        wm = LongTermWorldModel(obs_space, n, config.world_model, self.variant.ls)
        # The cognition features f(o) are the encoder's embeddings (docs/cpp.md item 19).
        self.embed_dim = int(wm.encoder.out_dim)
        behavior = LSActorCritic(wm.feat_dim, n, config.behavior, config.world_model.bins,
                                 return_end=self.variant.ls.return_end)
        return wm, behavior

    def policy(self, obs: dict[str, Any], state=None, mode="sample", predict: bool = True, generator=None):
        # The cognition observer reads info["prior_recon"] / info["prior_reward"] (ε_o, r̂ of Eq. 19).
        return super().policy(obs, state, mode=mode, predict=predict, generator=generator)

    def state_dict(self) -> dict[str, Any]:
        state = super().state_dict()
        state["variant"]["cpp"] = {"agent": self.agent_name, "context_dim": self.context_dim}
        return state


def make_cpp_agent(agent_name: str, obs_space: gym.spaces.Dict, act_space: gym.spaces.Discrete,
                   config: AgentConfig | VariantConfig) -> CPPAgent:
    """Build a CPP agent (one of CPP_AGENTS; the ablations share the networks, their difference is
    the cognition config the observer runs). `config` as for `variants.make_agent` (LS-Imagine
    defaults, intrinsic head on)."""
    if agent_name not in CPP_AGENTS:
        raise ValueError(f"unknown CPP agent {agent_name!r}; expected one of {CPP_AGENTS}")
    require_discrete(agent_name, act_space)
    return CPPAgent(obs_space, act_space, _variant(agent_name, config), agent_name=agent_name)
