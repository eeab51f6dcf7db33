"""A conditioner: the part of an agent's acting step that computes the networks' conditioning
from the step stream itself (CPP's cognition stack, `cpp_mujoco.cpp.acting.Cognition`).

`Agent.policy` calls it around the networks, for a batch of envs B:

    conditioner.settle(step)               # the step's arrival (a no-op if `Agent.settle` did it)
    record = conditioner.begin(step)       # before: {"wm_cond" (B, C_wm), "ac_cond" (B, C_ac), ...}
    ... encoder, RSSM posterior with wm_cond, actor with ac_cond, prior predictions ...
    probe = conditioner.end(step, info)    # after: with info["embed"], info["prior_recon"], info["prior_reward"]

`step` holds the agent's observation keys, "is_first" and the keys in `inputs` (e.g. the action
and reward that arrived with the step). `begin`'s values are what the step records with it
(`fields`: key -> (shape, dtype), the replay fields the agent adds); `end`'s are per-env values
for inspection (the viewer's probe keys: "phase", "U", "theta", "jump").

The conditioner of a training run belongs to the agent (`Agent.conditioner`, checkpointed with
its weights). Evaluation and the viewer act with forks of it (`fork`), which start from its state
and never write back.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Conditioner(Protocol):
    num_envs: int
    inputs: tuple[str, ...]
    fields: dict[str, tuple[tuple[int, ...], Any]]

    def settle(self, step: dict[str, np.ndarray]) -> None:
        """As the step arrives: what the previous step's outcome decides (CPP: commit step t-1 with
        the action that led here, reset the envs that start an episode), once per step, so the
        conditioner's state is up to date before anything reads it (evaluation, checkpoints)."""

    def begin(self, step: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Before the networks (settling the step first if it was not): the step's conditioning ("wm_cond", "ac_cond") and the rest of its record."""

    def end(self, step: dict[str, np.ndarray], info: dict[str, Any]) -> dict[str, np.ndarray]:
        """After the networks, with the policy's info; returns per-env values for inspection."""

    def prefetch(self, step: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        """`end`'s arguments announced ahead of it, so forks of one state can batch their reads of
        it (evaluation's per-episode forks); changes nothing `end` computes."""

    def fork(self, num_envs: int) -> "Conditioner":
        """A conditioner of `num_envs` envs that starts from this one's state and never writes back."""

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any]) -> None: ...
