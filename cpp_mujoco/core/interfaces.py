"""The interfaces between the layers: what an agent offers, the per-step observer hook, and a
built run (an agent with its observers). Everything else imports downwards from here.

An agent is a spec (`cpp_mujoco.agents.AgentSpec`) whose builder `build(cfg, obs_space, act_space)
returns a `Built`. `Built` holds the agent (`AgentLike`) and a list of observers.
The training loop calls, for every vector step:

    step = driver.step(action)                        # obs keys, action, reward, is_first, is_terminal
    for o in observers: step.update(o.on_step(step, info))   # before the policy: e.g. the affordance map
    agent.settle(policy_obs(step), state)             # the step's arrival (CPP: commit step t-1 to memory)
    action, state, agent_info = agent.policy(policy_obs(step), state)   # prefill: agent.random_step
    step.update(agent_info.get("record", {}))         # what the agent's acting step records (CPP: φ, c, θ, j_t)
    for o in observers: step.update(o.on_policy(step, agent_info))  # after it: e.g. jump labels by its j_t
    index = replay.add(step)                          # flat replay indices of this step
    for o in observers: o.on_added(index, step, agent_info, replay)   # e.g. resolve pending labels

`policy_obs(step)` holds the env's observation keys, the observers' `policy_keys`, "is_first" and
the agent's `inputs` (keys its acting step reads: CPP's cognition reads the action and reward that
arrived with the step and the step's affordance maps). Observers declare the extra replay fields
they produce (`fields`: key -> (shape, dtype)) and the extra observation keys the agent sees
(`obs_spaces`); the agent declares what it records (`AgentLike.fields`); the agent and the replay
are built with them. LS-Imagine and CPP plug in here: the affordance pipeline as an observer adding
the affordance channel and intrinsic reward (`cpp_mujoco.ls_imagine.observer`), CPP's cognition
inside the agent's acting step (`cpp_mujoco.cpp.acting`) with an observer that labels jumps by its
decisions (`cpp_mujoco.cpp.observer`), jump labels written back with `replay.set`. Observers are
checkpointed with the run (`state_dict`); the agent's state includes its cognition.

Evaluation episodes (and the viewer's checkpoint policy) use `observer.evaluator(num_envs)`, an
observer of their own that never touches the run's state, and a policy state whose conditioner
is a fork of the run's (`agent.start(n, agent.conditioner.fork(n))`); for every step of the eval envs:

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
    """What the driver, replay, evaluation and viewer use of an agent (`cpp_mujoco.agent.Agent`, which every built-in agent is, implements it)."""

    obs_space: gym.spaces.Dict
    act_space: gym.Space
    # Step keys the acting step reads beyond the observation keys, the fields it records with every
    # step (key -> (shape, dtype)) and its conditioner (`cpp_mujoco.agent.conditioner`; None: none).
    inputs: tuple[str, ...]
    fields: dict[str, tuple[tuple[int, ...], Any]]
    conditioner: Any

    def policy(self, obs: dict[str, Any], state: Any = None, mode: str = "sample", predict: bool = False,
               generator: Any = None) -> tuple[np.ndarray, Any, dict[str, Any]]:
        """One action per env of a (B, ...) observation batch, the next state, and info. `generator`:
        None (torch's global RNG) or one torch.Generator per env for every draw (evaluation)."""

    def start(self, batch: int, conditioner: Any = None) -> Any:
        """The policy state before a batch's first step (with `conditioner`: a fork of the run's)."""

    def settle(self, obs: dict[str, Any], state: Any = None) -> None:
        """The step's arrival: a conditioner takes in what the previous action led to."""

    def random_step(self, obs: dict[str, Any], state: Any, rng: np.random.Generator
                    ) -> tuple[np.ndarray, Any, dict[str, Any]]:
        """Prefill: uniform random actions; info["record"] as `policy` records the step."""

    def train(self, batch: dict[str, Any]) -> dict[str, float]:
        """One update from a (B, T, ...) replay batch; returns scalar metrics."""

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any], warm_start: bool = False) -> None: ...


class Observer:
    """Base hook: does nothing. Subclass and override what you need."""

    fields: dict[str, tuple[tuple[int, ...], Any]] = {}
    # Keys of `fields` the policy also receives (e.g. an image channel).
    policy_keys: tuple[str, ...] = ()

    def obs_spaces(self) -> dict[str, gym.Space]:
        """Extra observation spaces the agent is built with (keys also in `fields`)."""
        return {}

    def on_step(self, step: dict[str, np.ndarray], info: dict[str, Any]) -> dict[str, np.ndarray]:
        """Called after every env step (and the first reset) with the step record (B, ...), before
        the policy acts on it. Returns values (B, ...) for this observer's fields, and any step
        keys the policy's inputs name."""
        return {}

    def on_policy(self, step: dict[str, np.ndarray], agent_info: dict[str, Any] | None) -> dict[str, np.ndarray]:
        """After the policy acted on `step` (which now holds the agent's record), with its info
        (in prefill, that of `random_step`). Returns values for this observer's remaining fields."""
        return {}

    def on_added(self, index: np.ndarray, step: dict[str, np.ndarray], agent_info: dict[str, Any] | None,
                 replay) -> None:
        """After the step went into replay at flat `index` (B,)."""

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
