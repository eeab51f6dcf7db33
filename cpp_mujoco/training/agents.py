"""Agent registry and the per-step hook ("observer") interface between env steps and the agent.

An agent plugin is a builder `build(cfg, obs_space, act_space) -> Built`. `Built` holds the agent
(with the core's interface: `policy`, `train`, `state_dict`, `load_state_dict`, `decode`) and a
list of observers. The training loop calls, for every vector step:

    step = driver.step(action)                        # obs keys, action, reward, is_first, is_terminal
    for o in observers: step.update(o.on_step(step, info))   # add fields, e.g. "wm_cond", affordance map
    action, state, agent_info = agent.policy(policy_obs(step), state)
    index = replay.add(step)                          # flat replay indices of this step
    for o in observers: o.on_added(index, step, agent_info, replay)   # e.g. resolve pending labels

Observers declare the extra replay fields they produce (`fields`: key -> (shape, dtype)) and the
extra observation keys the agent sees (`obs_spaces`), so the agent and the replay are built with
them. LS-Imagine/CPP plug in here: the affordance pipeline as an observer adding the affordance
channel and intrinsic reward, the cognition stack adding "wm_cond"/"ac_cond" (phase, memory
context) and reading `agent_info["embed"]`/prior predictions, jump labels written back with
`replay.set`. Observers are checkpointed with the run (`state_dict`).

Evaluation episodes (and the viewer's checkpoint policy) use `observer.evaluator(num_envs)`, an
observer of their own that never touches the run's state; for every step of the eval envs:

    step = {obs keys, "is_first", "reward" (that arrived with the obs), "action" (each env's last)}
    for e in evaluators: step.update(e.on_step(step, {}))
    action, state, agent_info = agent.policy(policy_obs(step), state, mode="mode")
    for e in evaluators: e.on_policy(step, agent_info)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import gymnasium as gym
import numpy as np

from cpp_mujoco.training.config import TrainConfig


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

    def relabel(self, replay, source: dict[str, Any]) -> None:
        """A warm start (`init_replay`) loaded another run's replay; ``source`` is that run's
        config with every field filled in. Rewrite this observer's fields where this run computes
        them differently, or raise ValueError if they cannot be. Default: nothing to rewrite."""

    def evaluator(self, num_envs: int) -> "Observer":
        """The observer of `num_envs` evaluation envs (see the module docstring). Default: one that
        adds nothing."""
        return Observer()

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
    agent: Any
    observers: list[Observer] = field(default_factory=list)


def _build_dreamerv3(cfg: TrainConfig, obs_space: gym.spaces.Dict, act_space: gym.spaces.Discrete) -> Built:
    """The core agent with the intrinsic-reward head and the affordance observer storing only the
    intrinsic reward: the same reward as ls_imagine, no affordance channel, no jumps, so that the
    comparison isolates the long-term machinery. `--set intrinsic=false` (and dmc tasks): plain DreamerV3."""
    from cpp_mujoco.agent import Agent

    if not cfg.intrinsic:
        return Built(Agent(obs_space, act_space, cfg.agent_core_config()))
    from cpp_mujoco.agent.variants import VariantConfig, make_agent

    observer = affordance_observer(cfg, obs_space, labels=False)
    agent = make_agent("dreamerv3", obs_space, act_space,
                       VariantConfig(core=cfg.agent_core_config(), intrinsic_head=True))
    return Built(agent, [observer])


def affordance_observer(cfg: TrainConfig, obs_space: gym.spaces.Dict, labels: bool):
    """The run's affordance observer: its task's shipped U-Net, intrinsic reward and, with `labels`,
    jump labels by the run's LS-Imagine section (cap delta_max, gate zoomed_std)."""
    from cpp_mujoco.affordance.predictor import AffordancePredictor
    from cpp_mujoco.training.affordance_observer import AffordanceObserver

    core, ls = cfg.agent_core_config(), cfg.ls_imagine_config()
    device = cfg.device if cfg.device.startswith("cuda") else "cpu"
    return AffordanceObserver(cfg.task, cfg.num_envs, obs_space["rgb"].shape,
                              predictor=AffordancePredictor.load(device=device, labels=cfg.affordance_labels),
                              gamma=float(core.behavior.gamma), labels=labels,
                              max_steps=int(ls.delta_max), zoomed_std=ls.zoomed_std,
                              intrinsic_scale=cfg.intrinsic_scale, intrinsic_reward=cfg.intrinsic_reward,
                              intrinsic_sigma=cfg.intrinsic_sigma)


def _build_ls_imagine(cfg: TrainConfig, obs_space: gym.spaces.Dict, act_space: gym.spaces.Discrete) -> Built:
    """LS-Imagine: the variant agent (affordance channel, long-term branch, mixed imagination) and
    the affordance observer (maps, zoom, intrinsic reward, jump labels written back into replay)."""
    from cpp_mujoco.agent.variants import make_agent

    observer = affordance_observer(cfg, obs_space, labels=True)
    agent = make_agent("ls_imagine", obs_space, act_space, _variant_config(cfg))
    return Built(agent, [observer])


def _variant_config(cfg: TrainConfig):
    """The agent core and the run's LS-Imagine section (ls_imagine and the CPP agents)."""
    from cpp_mujoco.agent.variants import VariantConfig

    return VariantConfig(core=cfg.agent_core_config(), ls=cfg.ls_imagine_config())


def _build_cpp(cfg: TrainConfig, obs_space: gym.spaces.Dict, act_space: gym.spaces.Discrete) -> Built:
    """CPP (and its ablations, by `cfg.agent`): `CPPAgent` (LS-Imagine + φ-conditioned world model,
    [φ, c]-conditioned actor-critic, w_explore entropy scaling) and the cognition observer, which
    wraps the affordance observer and a `CognitionBatch` (the run's `cpp` config section)."""
    from cpp_mujoco.agent.cpp import make_cpp_agent
    from cpp_mujoco.training.cognition_observer import CognitionObserver

    affordance = affordance_observer(cfg, obs_space, labels=True)
    agent = make_cpp_agent(cfg.agent, obs_space, act_space, _variant_config(cfg))
    observer = CognitionObserver(affordance, cfg.num_envs, agent.embed_dim, int(act_space.n),
                                 cfg.cognition_config())
    return Built(agent, [observer])


AGENT_BUILDERS: dict[str, Callable[[TrainConfig, gym.spaces.Dict, gym.spaces.Discrete], Built]] = {
    "dreamerv3": _build_dreamerv3,
    "ls_imagine": _build_ls_imagine,
    "cpp": _build_cpp,
    "cpp_no_pacc": _build_cpp,
    "cpp_no_dmis": _build_cpp,
    "cpp_no_umpr": _build_cpp,
}
AVAILABLE_AGENTS = tuple(AGENT_BUILDERS)


def agent_obs_space(obs_space: gym.spaces.Dict, observers: list[Observer]) -> gym.spaces.Dict:
    spaces = dict(obs_space.spaces)
    for o in observers:
        spaces.update(o.obs_spaces())
    return gym.spaces.Dict(spaces)


def build(cfg: TrainConfig, obs_space: gym.spaces.Dict, act_space: gym.spaces.Discrete) -> Built:
    from cpp_mujoco.training.config import validate_agent

    validate_agent(cfg.agent)
    return AGENT_BUILDERS[cfg.agent](cfg, obs_space, act_space)
