"""Gymnasium registration: every YAML spec in ``cpp_mujoco/tasks`` becomes an env id."""

from __future__ import annotations

import gymnasium as gym
from gymnasium.envs.registration import WrapperSpec

from cpp_mujoco.envs.spec import TaskSpec, load_specs

_SPECS: dict[str, TaskSpec] = {}


def specs() -> dict[str, TaskSpec]:
    """The shipped task specs by id, loaded once."""
    if not _SPECS:
        _SPECS.update(load_specs())
    return _SPECS


def get_spec(task: str) -> TaskSpec:
    """Look a task up by id (``cpp_mujoco/HarvestLog-v0``) or short name (``HarvestLog-v0``)."""
    table = specs()
    full = task if "/" in task else f"cpp_mujoco/{task}"
    if full not in table:
        raise ValueError(f"unknown task {task!r}; valid tasks: {', '.join(sorted(table))}")
    return table[full]


def make_forage_env(task: str, **kwargs):
    """Gymnasium entry point: the unwrapped :class:`ForageEnv` for ``task``."""
    from cpp_mujoco.envs.forage_env import ForageEnv

    return ForageEnv(get_spec(task), **kwargs)


def level_time_limit(env: gym.Env) -> gym.Env:
    """The registered ids' last wrapper: a ``TimeLimit`` at the env's level's episode limit, unless
    ``gymnasium.make(id, max_episode_steps=n)`` has already set one (an explicit limit wins).

    The ids register no ``max_episode_steps`` of their own because the limit depends on the
    ``level`` keyword, which only the made env knows; the wrapper stack is the one a registered
    limit gives (``TimeLimit`` outermost), and ``env.spec.max_episode_steps`` is the limit in force.
    ``max_episode_steps=-1`` (gymnasium's way to drop the limit) keeps the level's; a
    :class:`~cpp_mujoco.envs.forage_env.ForageEnv` made directly has no limit.
    """
    if env.spec is not None and env.spec.max_episode_steps is not None:
        return env
    return gym.wrappers.TimeLimit(env, env.unwrapped.max_episode_steps)


def register_envs() -> None:
    """Register every shipped task with Gymnasium; ``gymnasium.make(id, level=...)`` picks a level."""
    limit = WrapperSpec("LevelTimeLimit", "cpp_mujoco.envs.registration:level_time_limit", kwargs={})
    for spec in specs().values():
        if spec.id not in gym.registry:
            gym.register(id=spec.id, entry_point="cpp_mujoco.envs.registration:make_forage_env",
                         kwargs={"task": spec.id}, additional_wrappers=(limit,))


def make(task: str, **kwargs) -> gym.Env:
    """``gymnasium.make`` for a task id or short name, with a clear error for unknown ones."""
    return gym.make(get_spec(task).id, **kwargs)
