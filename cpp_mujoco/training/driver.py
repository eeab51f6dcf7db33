"""Steps a gymnasium vector env and turns its output into replay/agent step records.

Gymnasium 1.x vector envs autoreset in NEXT_STEP mode: after a step that ends an episode
(terminated or truncated) for env i, the *next* `step` call ignores env i's action and returns
the first observation of a new episode, with reward 0 and terminated = truncated = False.
The driver tracks which envs ended on the previous call and marks that returned step
`is_first`, with a zero action and reward 0; `is_terminal` is set only on real terminations (a
truncated episode's last step is not terminal: its value is bootstrapped). So every step record
follows the agent's batch contract (cpp_mujoco/agent/agent.py): `action` is the action that led
to this observation and `reward` the reward received on arriving here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import gymnasium as gym
import numpy as np
from gymnasium.vector import AsyncVectorEnv, AutoresetMode, SyncVectorEnv

from cpp_mujoco.core.actions import ActionSpec


@dataclass
class Episode:
    env: int
    ret: float
    length: int
    success: bool
    info: dict[str, Any] = field(default_factory=dict)


class Driver:
    def __init__(self, env_fns: list[Callable[[], gym.Env]], vector: str = "sync"):
        if vector == "async":
            # spawn, not fork: forking a process that already runs torch/EGL threads can deadlock.
            self.envs = AsyncVectorEnv(env_fns, autoreset_mode=AutoresetMode.NEXT_STEP, context="spawn")
        else:
            self.envs = SyncVectorEnv(env_fns, autoreset_mode=AutoresetMode.NEXT_STEP)
        self.num_envs = len(env_fns)
        self.obs_space = self.envs.single_observation_space
        self.act_space = self.envs.single_action_space
        self.actions = ActionSpec.of(self.act_space)
        self._ended = np.zeros(self.num_envs, bool)
        self._ret = np.zeros(self.num_envs, np.float64)
        self._len = np.zeros(self.num_envs, np.int64)

    def reset(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        obs, info = self.envs.reset()  # each env's SeedSchedule picks its seed
        n = self.num_envs
        self._ended[:] = False
        self._ret[:] = 0
        self._len[:] = 0
        step = dict(obs)
        step.update(action=self.actions.noop(n), reward=np.zeros(n, np.float32),
                    is_first=np.ones(n, bool), is_terminal=np.zeros(n, bool))
        return step, info

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, Any], list[Episode]]:
        """One vector step. Returns the step record (B, ...), the vector info and the episodes
        that ended with this step."""
        action = self.actions.check(action, self.num_envs)
        obs, reward, terminated, truncated, info = self.envs.step(action)
        first = self._ended.copy()
        step = dict(obs)
        recorded = np.where(first.reshape(-1, *[1] * (action.ndim - 1)), self.actions.noop(self.num_envs), action)
        step.update(action=recorded, reward=np.where(first, 0.0, reward).astype(np.float32),
                    is_first=first, is_terminal=np.asarray(terminated, bool) & ~first)
        ended = (np.asarray(terminated) | np.asarray(truncated)) & ~first
        self._ret = np.where(first, 0.0, self._ret + step["reward"])
        self._len = np.where(first, 0, self._len + 1)
        episodes = []
        for i in np.flatnonzero(ended):
            success = bool(info["success"][i]) if "success" in info and info.get("_success", [True] * self.num_envs)[i] else False
            episodes.append(Episode(int(i), float(self._ret[i]), int(self._len[i]), success))
        self._ended = ended
        return step, info, episodes

    def episodes_started(self) -> list[int]:
        """Per env, the number of resets so far (the seed schedule's position; checkpointed)."""
        return [int(e) for e in self.envs.get_attr("episode")]

    def close(self) -> None:
        self.envs.close()
