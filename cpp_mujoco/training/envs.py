"""Env factories for training and evaluation, and the seed schedule that keeps them apart.

Every training episode is generated from an explicit integer seed (so a run's worlds are a
function of (run seed, env index, episode number) and a resumed run continues the schedule);
evaluation uses the held-out seeds EVAL_SEED_BASE + k, which no training seed can equal, and
validation (choosing a checkpoint) its own held-out seeds VALIDATION_SEED_BASE + k.
"""

from __future__ import annotations

from typing import Callable

import gymnasium as gym

from cpp_mujoco.training.config import TrainConfig

EVAL_SEED_BASE = 2 ** 31           # evaluation (test) seeds: EVAL_SEED_BASE + k
VALIDATION_SEED_BASE = 2 ** 31 + 2 ** 30  # validation seeds, for choosing a checkpoint or a stage's length
                                   # without playing the test seeds (k < 2**30 keeps the two apart)
SEED_SPLITS = {"test": EVAL_SEED_BASE, "validation": VALIDATION_SEED_BASE}
TRAIN_SEED_MOD = 2 ** 31           # training seeds are < TRAIN_SEED_MOD


def train_seed(run_seed: int, env_index: int, episode: int) -> int:
    return ((run_seed * 1024 + env_index) * 2 ** 20 + episode) % TRAIN_SEED_MOD


def eval_seeds(episodes: int, split: str = "test") -> list[int]:
    """The first `episodes` held-out seeds of `split`: "test" (the protocol's) or "validation"."""
    if split not in SEED_SPLITS:
        raise ValueError(f"unknown seed split {split!r}; valid: {', '.join(SEED_SPLITS)}")
    return [SEED_SPLITS[split] + k for k in range(episodes)]


class SeedSchedule(gym.Wrapper):
    """Replaces `reset(seed=None)` (what vector envs' autoreset calls) by the next seed of this
    env's training schedule. `episode` is the number of resets so far (checkpointed)."""

    def __init__(self, env: gym.Env, run_seed: int, env_index: int, episode: int = 0):
        super().__init__(env)
        self.run_seed, self.env_index, self.episode = run_seed, env_index, episode

    def reset(self, *, seed=None, options=None):
        if seed is None:
            seed = train_seed(self.run_seed, self.env_index, self.episode)
        self.episode += 1
        return self.env.reset(seed=seed, options=options)


def make_task_env(cfg: TrainConfig) -> gym.Env:
    """One env of the run's task (no seed schedule)."""
    if cfg.env.task.startswith("dmc/"):
        from cpp_mujoco.envs.dmc import DMCEnv

        env: gym.Env = DMCEnv(cfg.env.task, action_repeat=cfg.env.action_repeat or 2, bins=cfg.env.dmc_bins)
        limit = cfg.env.max_episode_steps or 1000 // (cfg.env.action_repeat or 2)
        return gym.wrappers.TimeLimit(env, limit)
    import cpp_mujoco  # noqa: F401  (registers the tasks)

    kwargs: dict = {} if cfg.env.max_episode_steps is None else {"max_episode_steps": cfg.env.max_episode_steps}
    if cfg.env.level is not None:
        kwargs["level"] = cfg.env.level
    if cfg.env.spawn_distance is not None:
        kwargs["spawn_distance"] = tuple(cfg.env.spawn_distance)
    return gym.make(cfg.env.task, **kwargs)


def max_steps(env: gym.Env) -> int:
    spec = env.spec
    if spec is not None and spec.max_episode_steps:
        return int(spec.max_episode_steps)
    limit = getattr(env, "_max_episode_steps", None)
    return int(limit) if limit else 1000


def train_env_fns(cfg: TrainConfig, episodes: list[int] | None = None) -> list[Callable[[], gym.Env]]:
    """Factories for the run's training envs, each wrapped in its seed schedule."""
    episodes = episodes or [0] * cfg.env.num_envs

    def factory(i: int) -> Callable[[], gym.Env]:
        return lambda: SeedSchedule(make_task_env(cfg), cfg.run.seed, i, episodes[i])

    return [factory(i) for i in range(cfg.env.num_envs)]


def space_of(cfg: TrainConfig) -> tuple[gym.spaces.Dict, gym.spaces.Discrete]:
    env = make_task_env(cfg)
    spaces = env.observation_space, env.action_space
    env.close()
    return spaces


__all__ = ["EVAL_SEED_BASE", "VALIDATION_SEED_BASE", "SEED_SPLITS", "train_seed", "eval_seeds", "SeedSchedule", "make_task_env", "max_steps",
           "train_env_fns", "space_of"]
