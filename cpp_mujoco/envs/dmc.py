"""dm_control suite pixel tasks as Gymnasium envs for the same trainer: `dmc/<domain>-<task>`.

Observation: Dict(rgb=(64, 64, 3) uint8) from one camera; action repeat 2 (DreamerV3's setting);
episodes of 1000 physics steps (500 agent steps) end by truncation.

Actions: by default the suite's own continuous actions, as a Box in [-1, 1] per dimension mapped
linearly onto the task's bounds (DreamerV3's normalised actions). With `bins` set, a Discrete
space instead (docs/decisions.md, "dmc actions: continuous, or discretised on request"):
  - every action dimension gets `bins` evenly spaced values in [low, high] (bins=3: low, 0, high);
  - the joint product of bins is used while it has at most MAX_JOINT actions (cartpole: 3,
    reacher/ball_in_cup/pendulum/acrobot: <= 9, hopper 9*9=81 with bins 3...),
  - otherwise a per-dimension set: noop plus each single dimension at each non-zero bin
    (cheetah with bins 3: 1 + 6 * 2 = 13 actions), so actions stay few for many joints.
"""

from __future__ import annotations

import itertools
import os

import gymnasium as gym
import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

MAX_JOINT = 81
CAMERAS = {"quadruped": 2}  # DreamerV3 uses camera 2 for quadruped, 0 elsewhere


def _suite_tasks() -> list[str]:
    from dm_control import suite

    return [f"dmc/{d}-{t}" for d, t in suite.ALL_TASKS]


def validate_dmc_task(task: str) -> str:
    """`dmc/cartpole-swingup` (underscores or hyphens inside names are both fine)."""
    valid = _suite_tasks()
    body = task[len("dmc/"):]
    for name in valid:
        domain, tsk = name[len("dmc/"):].split("-", 1)
        if body in (f"{domain}-{tsk}", f"{domain}_{tsk}", f"{domain}-{tsk.replace('_', '-')}"):
            return name
    raise ValueError(f"unknown dm_control task {task!r}; valid dmc tasks: {', '.join(valid)}")


def action_table(low: np.ndarray, high: np.ndarray, bins: int) -> np.ndarray:
    """(n_actions, dims) table of continuous actions, see the module docstring."""
    dims = low.shape[0]
    levels = np.linspace(0.0, 1.0, bins)
    values = [low[d] + levels * (high[d] - low[d]) for d in range(dims)]
    if bins ** dims <= MAX_JOINT:
        return np.array(list(itertools.product(*values)), np.float32)
    zero = np.clip(np.zeros(dims), low, high)
    rows = [zero]
    for d in range(dims):
        for v in values[d]:
            if not np.isclose(v, zero[d]):
                row = zero.copy()
                row[d] = v
                rows.append(row)
    return np.array(rows, np.float32)


class DMCEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, task: str, size: int = 64, action_repeat: int = 2, bins: int | None = None,
                 render_mode: str | None = "rgb_array"):
        import mujoco
        from dm_control import suite

        self.task_id = validate_dmc_task(task)
        domain, name = self.task_id[len("dmc/"):].split("-", 1)
        self._env = suite.load(domain, name, task_kwargs={"random": 0})
        self._repeat = action_repeat
        self._camera = CAMERAS.get(domain, 0)
        self._size = size
        spec = self._env.action_spec()
        self._low, self._high = spec.minimum.astype(np.float64), spec.maximum.astype(np.float64)
        if bins is None:
            self.actions = None
            self.action_space = gym.spaces.Box(-1.0, 1.0, spec.shape, np.float32)
        else:
            self.actions = action_table(self._low, self._high, bins)
            self.action_space = gym.spaces.Discrete(len(self.actions))
        self.observation_space = gym.spaces.Dict(
            {"rgb": gym.spaces.Box(0, 255, (size, size, 3), np.uint8)})
        self.render_mode = render_mode
        # One renderer per env (dm_control's Physics.render builds a new scene per call).
        self._renderer = mujoco.Renderer(self._env.physics.model.ptr, size, size)

    def _obs(self) -> dict[str, np.ndarray]:
        self._renderer.update_scene(self._env.physics.data.ptr, camera=self._camera)
        return {"rgb": self._renderer.render().copy()}

    def reset(self, *, seed: int | None = None, options=None):
        super().reset(seed=seed)
        # The task's RandomState drives the initial state; reseed it from gymnasium's RNG.
        self._env.task._random = np.random.RandomState(int(self.np_random.integers(2 ** 31)))
        self._env.reset()
        return self._obs(), {"success": False}

    def _physics_action(self, action) -> np.ndarray:
        if self.actions is not None:
            return self.actions[int(action)]
        action = np.asarray(action, np.float64)
        if action.shape != self.action_space.shape:
            raise ValueError(f"expected an action of shape {self.action_space.shape} in [-1, 1], got {action.shape}")
        unit = (np.clip(action, -1.0, 1.0) + 1.0) / 2.0
        return self._low + unit * (self._high - self._low)

    def step(self, action):
        act = self._physics_action(action)
        reward, terminated, truncated = 0.0, False, False
        for _ in range(self._repeat):
            ts = self._env.step(act)
            reward += ts.reward or 0.0
            if ts.last():
                terminated = ts.discount == 0
                truncated = not terminated
                break
        return self._obs(), float(reward), bool(terminated), bool(truncated), {"success": False}

    def render(self):
        return self._obs()["rgb"]

    def close(self):
        if getattr(self, "_renderer", None) is not None:
            self._renderer.close()
            self._renderer = None
