"""The CPP agent: LS-Imagine's parts + the cognition stack's conditioning (docs/design.md "Phase and memory conditioning").

`cpp_agent` builds the core `Agent` from LS-Imagine's parts (`cpp_mujoco.ls_imagine.parts`) and adds:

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
  * Its acting step runs the cognition stack (`cpp_mujoco.cpp.acting.Cognition`, the parts'
    conditioner): the policy computes φ, c and θ itself and records them with the step.
  * Eq. 12 belongs to data collection (the acting step's jump decision at θ, which the
    affordance observer's zoom and jump labels follow). Imagination jumps by LS-Imagine's rule and threshold
    (`ls_imagine.jump_threshold`, 0.5, and `ls_imagine.jump_prob`): the jump head already learned
    from labels gated by θ_t, so thresholding it at θ_t again would count θ twice
    (docs/decisions.md "CPP imagines with LS-Imagine's jump rule, not θ_t"). θ_t stays in replay
    (`THETA_KEY`) for the viewer and the diagnostics.

The cognition features f(o) are the encoder's embeddings (docs/cpp.md item 19), of size
`agent.wm.encoder.out_dim`. The policy predicts the prior's ô_t and r̂_t on every step: the
cognition's ε_o and reward error need them.
"""

from __future__ import annotations

import dataclasses
import functools

import gymnasium as gym
import torch

from cpp_mujoco.agent.agent import Agent
from cpp_mujoco.agent.config import AgentConfig
from cpp_mujoco.cpp.acting import PHASE_DIM, Cognition
from cpp_mujoco.cpp.memory import context_dim
from cpp_mujoco.cpp.stack import CognitionConfig
from cpp_mujoco.ls_imagine.long_term import LSImagineConfig, with_affordance, with_ls_heads
from cpp_mujoco.ls_imagine.parts import ls_parts, require_discrete

Tensor = torch.Tensor
CONDITIONED_HEADS = ("reward", "intrinsic")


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


def cpp_agent(obs_space: gym.spaces.Dict, act_space: gym.spaces.Discrete, core: AgentConfig,
              ls: LSImagineConfig = LSImagineConfig(), cognition: CognitionConfig | None = None,
              num_envs: int = 1, agent_name: str = "cpp") -> Agent:
    """LS-Imagine with the phase-conditioned world model (Eq. 11), the phase- and memory-aware
    actor-critic (Eq. 14), phase-scaled exploration (Eq. 2, the batch key "entropy_scale") and
    the cognition stack of `num_envs` training envs in its acting step (`cognition`: the run's
    `cpp` section). The ablations share the networks: they differ in the cognition config
    (`agent_name` is only the checkpoint's identity)."""
    require_discrete(agent_name, act_space)
    ls = dataclasses.replace(ls, intrinsic_head=True)
    obs_space = with_affordance(obs_space) if ls.affordance_channel else obs_space
    n = int(act_space.n)
    config = cpp_core_config(with_ls_heads(core, ls, long_term=True), n)
    parts = ls_parts(agent_name, ls, cpp={"context_dim": context_dim(n)})
    conditioner = functools.partial(Cognition, cognition, num_envs, action_dim=n)   # -> (feature_dim)
    return Agent(obs_space, act_space, config, dataclasses.replace(parts, conditioner=conditioner))
