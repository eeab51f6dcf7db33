"""The interfaces between the layers: what an agent offers, the per-step observer hook, and a
built run (an agent with its observers). Everything else imports downwards from here.

An agent is a spec (`cpp_mujoco.agents.AgentSpec`) whose builder `build(cfg, obs_space, act_space)
returns a `Built`. `Built` holds the agent (`AgentLike`) and a list of observers.
The training loop calls, for every vector step:

    step = driver.step(action)                        # obs keys, action, reward, is_first, is_terminal
    for o in observers: step.update(o.on_step(step, info))   # add fields, e.g. "wm_cond", affordance map
    action, state, agent_info = agent.policy(policy_obs(step), state)
    index = replay.add(step)                          # flat replay indices of this step
    for o in observers: o.on_added(index, step, agent_info, replay)   # e.g. resolve pending labels

Observers declare the extra replay fields they produce (`fields`: key -> (shape, dtype)) and the
extra observation keys the agent sees (`obs_spaces`), so the agent and the replay are built with
them. LS-Imagine and CPP plug in here: the affordance pipeline as an observer adding the affordance
channel and intrinsic reward (`cpp_mujoco.ls_imagine.observer`), the cognition stack adding
"wm_cond"/"ac_cond" (phase, memory context) and reading `agent_info["embed"]`/prior predictions
(`cpp_mujoco.cpp.observer`), jump labels written back with `replay.set`. Observers are
checkpointed with the run (`state_dict`).

Evaluation episodes (and the viewer's checkpoint policy) use `observer.evaluator(num_envs)`, an
observer of their own that never touches the run's state; for every step of the eval envs:

    step = {obs keys, "is_first", "reward" (that arrived with the obs), "action" (each env's last)}
    for e in evaluators: step.update(e.on_step(step, {}))
    action, state, agent_info = agent.policy(policy_obs(step), state, mode="mode")
    for e in evaluators: e.on_policy(step, agent_info)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import gymnasium as gym
import numpy as np


@runtime_checkable
class AgentLike(Protocol):
    """What the driver, replay, evaluation and viewer use of an agent (`cpp_mujoco.agent.Agent` and
    its LS-Imagine and CPP subclasses implement it)."""

    obs_space: gym.spaces.Dict
    act_space: gym.Space

    def policy(self, obs: dict[str, Any], state: Any = None, mode: str = "sample", predict: bool = False,
               generator: Any = None) -> tuple[np.ndarray, Any, dict[str, Any]]:
        """One action per env of a (B, ...) observation batch, the next state, and info. `generator`:
        None (torch's global RNG) or one torch.Generator per env for every draw (evaluation)."""

    def train(self, batch: dict[str, Any]) -> dict[str, float]:
        """One update from a (B, T, ...) replay batch; returns scalar metrics."""

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any], warm_start: bool = False) -> None: ...


class Observer:
    """Base hook: does nothing. Subclass and override what you need."""

    fields: dict[str, tuple[tuple[int, ...], Any]] = {}
    # Evaluators: whether on_policy needs the policy's prior predictions (agent.policy(predict=True)).
    needs_prediction: bool = False
    # Keys of `fields` the policy also receives (e.g. "wm_cond", "ac_cond", an image channel).
    policy_keys: tuple[str, ...] = ()

    def obs_spaces(self) -> dict[str, gym.Space]:
        """Extra observation spaces the agent is built with (keys also in `fields`)."""
        return {}

    def on_step(self, step: dict[str, np.ndarray], info: dict[str, Any]) -> dict[str, np.ndarray]:
        """Called after every env step (and the first reset) with the step record (B, ...).
        Returns values (B, ...) for this observer's fields."""
        return {}

    def on_added(self, index: np.ndarray, step: dict[str, np.ndarray], agent_info: dict[str, Any] | None,
                 replay) -> None:
        """After the step went into replay at flat `index` (B,); agent_info is the policy's info
        for this step (None during prefill)."""

    def relabel(self, replay, source: Any) -> None:
        """A warm start (`init_replay`) loaded another run's replay; ``source`` is that run's
        `TrainConfig`. Rewrite this observer's fields where this run computes
        them differently, or raise ValueError if they cannot be. Default: nothing to rewrite."""

    def evaluator(self, num_envs: int) -> "Observer":
        """The observer of `num_envs` evaluation envs (see the module docstring). Default: one that
        adds nothing."""
        return Observer()

    def batch_inputs(self, step: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Evaluators only: values (B, ...) that `on_step` needs and that depend on nothing but the
        step's rows and the run's networks (e.g. the U-Net's maps), computed once for a batch of
        per-episode evaluators (`training.episodes.PerEpisode` hands each its row in `step`).
        Default: none."""
        return {}

    def prefetch(self, step: dict[str, np.ndarray], agent_info: dict[str, Any]) -> None:
        """Evaluators only: `on_policy`'s arguments, announced to every per-episode evaluator of a
        batch (`training.episodes.PerEpisode`) before any of them gets `on_policy`, so that those
        reading shared state compute what they need of it for all rows at once (CPP: the cosines
        with the run's episodic memory). Changes nothing `on_policy` computes. Default: nothing."""

    def on_policy(self, step: dict[str, np.ndarray], agent_info: dict[str, Any]) -> None:
        """Evaluators only: after the policy acted on `step`, with its info."""

    def metrics(self) -> dict[str, float]:
        return {}

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        pass


@dataclass
class Built:
    """A built run: the agent and the observers that feed it."""

    agent: AgentLike
    observers: list[Observer] = field(default_factory=list)
