"""LS-Imagine's parts of an agent (`cpp_mujoco.agent.Parts`), and the two agents built from them.

  ls_imagine_agent   the core `Agent` with the long-term world model (`long_term.py`), the
                     affordance channel, the intrinsic-reward head and mixed imagination with the
                     Δ-aware return (`mixed_imagination.py`), all through `ls_parts`
  intrinsic_agent    the core with only LS-Imagine's intrinsic-reward head (summed with the
                     extrinsic reward in imagination; batches then need "intrinsic"): DreamerV3 with
                     the `intrinsic` recipe

CPP builds on `ls_parts` too (`cpp_mujoco.cpp.conditioning.cpp_agent`): its `wm_cond` / `ac_cond`
/ `entropy_scale` batch keys flow through the core's per-trajectory conditioning unchanged.

Training imagination (`LSImagination.rollout`, mixed_imagination's module docstring): the B*T
posterior starts plus the zoomed posteriors of the batch's zoomed steps (`ls.zoomed_starts`), mixed
imagination with LS-Imagine's stochastic jump rule (`ls.jump_threshold`, `ls.jump_prob`), then the
branched sequences (`ls.branch_sequences`).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import gymnasium as gym
import torch

from cpp_mujoco.agent.agent import Agent, Imagination, Parts, Rollout
from cpp_mujoco.agent.behavior import ActorCritic
from cpp_mujoco.agent.config import AgentConfig, to_dict
from cpp_mujoco.agent.rssm import Latent
from cpp_mujoco.agent.world_model import WorldModel

from .long_term import REWARD_FIELDS, LongTermWorldModel, LSImagineConfig, with_affordance, with_ls_heads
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


class LSImagination(Imagination):
    """Mixed long short-term imagination (mixed_imagination's module docstring)."""

    trajectory_cls = LSTrajectory

    def __init__(self, ls: LSImagineConfig):
        self.ls = ls

    def open_loop(self, wm: LongTermWorldModel, start: Latent, act: Callable[[Latent], Tensor], horizon: int,
                  wm_cond: Tensor | None) -> dict[str, Any]:
        """The training rule (jump_threshold, jump_prob; no extra starts, no branches); besides the
        latents and actions: is_jump (N, H) bool, delta, long_return (N, H) and long_latent (N, H),
        s'_t where a step jumped (decode it to see the jump's landing)."""
        return mixed_imagine(wm, start, act, horizon, wm_cond, self.ls.jump_threshold, self.ls.jump_prob)

    def rollout(self, wm: LongTermWorldModel, start: Latent, act, horizon: int, wm_cond: Tensor | None,
                ac_cond: Tensor | None, data: dict[str, Tensor]) -> Rollout:
        """LS-Imagine's training imagination (mixed_imagination's module docstring, steps 1-3):
        trajectories [B*T batch starts, R zoomed starts, Y branches], each with its source step."""
        ls = self.ls
        n = start.deter.shape[0]
        source = torch.arange(n, device=start.deter.device)
        zoomed = wm.last_zoomed if ls.zoomed_starts else None
        if zoomed is not None:  # the zoomed posteriors of this batch's last `wm.loss`
            rows = zoomed.rows.to(source.device)
            assert rows.shape == zoomed.latent.deter.shape[:1], (rows.shape, zoomed.latent.deter.shape)
            if rows.numel() and not (0 <= int(rows.min()) and int(rows.max()) < n):
                raise ValueError(f"zoomed rows must index the batch's {n} steps, got {rows.min()}..{rows.max()}")
            start = cat_latents([start, zoomed.latent])
            source = torch.cat([source, rows])
        pick = lambda x: None if x is None else x[source]  # noqa: E731  per-trajectory conditioning
        wm_cond, ac_cond = pick(wm_cond), pick(ac_cond)
        out = mixed_imagine(wm, start, lambda s: act(s, ac_cond), horizon, wm_cond,
                            ls.jump_threshold, ls.jump_prob)
        m = source.shape[0]
        latent, action = out["latent"], out["action"]
        fields = {k: out[k] for k in ("delta", "long_return", "is_jump")}
        fields["origin"] = torch.where(torch.arange(m, device=source.device) < n, BATCH_START, ZOOMED_START)
        cont0 = data["cont"].reshape(n)[source].float()
        if ls.branch_sequences:
            rows, b_latent, b_action = branch_sequences(
                wm, latent, out["indicator"], lambda s, r: act(s, None if ac_cond is None else ac_cond[r]),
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


def ls_networks(ls: LSImagineConfig):
    """The network builder of `Parts`: the long-term world model and the Δ-aware actor-critic."""

    def build(obs_space: gym.spaces.Dict, act_space: gym.spaces.Discrete, config: AgentConfig
              ) -> tuple[WorldModel, ActorCritic]:
        n = int(act_space.n)
        wm = LongTermWorldModel(obs_space, n, config.world_model, ls)
        behavior = LSActorCritic(wm.feat_dim, n, config.behavior, config.world_model.bins, return_end=ls.return_end)
        return wm, behavior

    return build


def identity(agent_name: str, ls: LSImagineConfig, **more: Any) -> dict[str, Any]:
    """What an LS-Imagine-based agent's checkpoint is checked against: its name and its LS-Imagine
    settings (the reward ones are loose: `REWARD_FIELDS`)."""
    return {"agent": agent_name, "ls": to_dict(ls), **more}


LOOSE = tuple(f"ls.{k}" for k in REWARD_FIELDS)


def ls_parts(agent_name: str, ls: LSImagineConfig, **identity_more: Any) -> Parts:
    """The long-term world model, mixed imagination and the identity of `agent_name`."""
    return Parts(networks=ls_networks(ls), imagination=LSImagination(ls),
                 identity=identity(agent_name, ls, **identity_more), loose=LOOSE)


def require_discrete(agent_name: str, act_space: gym.Space) -> None:
    """The LS-Imagine and CPP agents act in the forager tasks' Discrete action space (the jump
    action and the memory context count actions); plain DreamerV3 also takes continuous ones."""
    if not isinstance(act_space, gym.spaces.Discrete):
        raise ValueError(f"the {agent_name} agent needs a Discrete action space, got {act_space}; "
                         "continuous actions train with plain dreamerv3 (no ls_imagine section)")


def ls_imagine_agent(obs_space: gym.spaces.Dict, act_space: gym.spaces.Discrete, core: AgentConfig,
                     ls: LSImagineConfig = LSImagineConfig()) -> Agent:
    """LS-Imagine: the core + long-term branch + mixed long short-term imagination. `agent.obs_space`
    has the "affordance" key (`long_term.with_affordance`) when `ls.affordance_channel`."""
    require_discrete("ls_imagine", act_space)
    ls = dataclasses.replace(ls, intrinsic_head=True)
    obs_space = with_affordance(obs_space) if ls.affordance_channel else obs_space
    return Agent(obs_space, act_space, with_ls_heads(core, ls, long_term=True), ls_parts("ls_imagine", ls))


def intrinsic_agent(obs_space: gym.spaces.Dict, act_space: gym.spaces.Discrete, core: AgentConfig,
                    ls: LSImagineConfig = LSImagineConfig()) -> Agent:
    """DreamerV3 with LS-Imagine's intrinsic-reward head and nothing else of LS-Imagine (no
    affordance channel, no long-term branch)."""
    require_discrete("dreamerv3", act_space)
    ls = dataclasses.replace(ls, intrinsic_head=True, affordance_channel=False)
    return Agent(obs_space, act_space, with_ls_heads(core, ls, long_term=False),
                 Parts(identity=identity("dreamerv3", ls), loose=LOOSE))
