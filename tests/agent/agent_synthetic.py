"""Small synthetic environments for the agent's learning tests (numpy, batched, no gymnasium loop)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np


def bouncing_square_video(rng: np.random.Generator, batch: int, steps: int, size: int = 32, square: int = 10
                          ) -> np.ndarray:
    """Videos (batch, steps, size, size, 3) uint8 of a white square moving at constant speed and
    bouncing off the borders; the speed (2..3 px/step per axis, random signs) differs per video."""
    limit = size - square
    pos = rng.uniform(0, limit, (batch, 2))
    vel = rng.choice([-1, 1], (batch, 2)) * rng.uniform(2, 3, (batch, 2))
    frames = np.zeros((batch, steps, size, size, 3), np.uint8)
    grid = np.arange(size)
    for t in range(steps):
        top_left = np.round(pos).astype(int)
        rows = (grid[None] >= top_left[:, :1]) & (grid[None] < top_left[:, :1] + square)
        cols = (grid[None] >= top_left[:, 1:]) & (grid[None] < top_left[:, 1:] + square)
        frames[:, t] = 255 * (rows[:, :, None] & cols[:, None, :])[..., None]
        pos += vel
        over, under = pos > limit, pos < 0
        pos = np.where(over, 2 * limit - pos, np.where(under, -pos, pos))
        vel = np.where(over | under, -vel, vel)
    return frames


def video_space(size: int = 32) -> gym.spaces.Dict:
    return gym.spaces.Dict({"rgb": gym.spaces.Box(0, 255, (size, size, 3), np.uint8)})


def video_batch(frames: np.ndarray) -> dict[str, np.ndarray]:
    """A training batch for videos without actions or rewards (one dummy action)."""
    batch, steps = frames.shape[:2]
    is_first = np.zeros((batch, steps), bool)
    is_first[:, 0] = True
    return {"rgb": frames, "action": np.zeros((batch, steps), np.int64), "reward": np.zeros((batch, steps), np.float32),
            "is_first": is_first, "is_terminal": np.zeros((batch, steps), bool)}


class ColourTask:
    """A batch of envs showing one of `n` colours as a uniform image; reward 1 for pressing the
    action of that colour, then a new random colour. Episodes last `length` steps (truncated).

    With `continuous`, the action is a in [-1, 1]^1 and the reward 1 - |a - target(colour)|, the
    targets evenly spaced in [-0.6, 0.6] (`TARGET`): uniform random actions earn 0.38 on average
    with 3 colours, the best single action (0) 0.6, the colour's target 1."""

    COLOURS = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255], [255, 255, 0]], np.uint8)
    TARGET = 0.6

    def __init__(self, num_envs: int, n: int = 3, size: int = 16, length: int = 10, seed: int = 0,
                 continuous: bool = False):
        self.num_envs, self.n, self.size, self.length = num_envs, n, size, length
        self.continuous = continuous
        self.rng = np.random.default_rng(seed)
        self.observation_space = gym.spaces.Dict({"rgb": gym.spaces.Box(0, 255, (size, size, 3), np.uint8)})
        if continuous:
            self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
            self.targets = np.linspace(-self.TARGET, self.TARGET, n)
        else:
            self.action_space = gym.spaces.Discrete(n)

    def noop(self) -> np.ndarray:
        """The action recorded on an episode's first step."""
        if self.continuous:
            return np.zeros((self.num_envs, 1), np.float32)
        return np.zeros(self.num_envs, np.int64)

    def random_action(self, rng: np.random.Generator) -> np.ndarray:
        if self.continuous:
            return rng.uniform(-1.0, 1.0, (self.num_envs, 1)).astype(np.float32)
        return rng.integers(0, self.n, self.num_envs)

    def _obs(self, is_first: bool) -> dict[str, np.ndarray]:
        rgb = np.broadcast_to(self.COLOURS[self.colour][:, None, None], (self.num_envs, self.size, self.size, 3))
        return {"rgb": np.ascontiguousarray(rgb), "is_first": np.full(self.num_envs, is_first)}

    def reset(self) -> dict[str, np.ndarray]:
        self.t = 0
        self.colour = self.rng.integers(0, self.n, self.num_envs)
        return self._obs(True)

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray, bool]:
        """Returns (next obs, reward, episode over). After the last step the caller resets."""
        if self.continuous:
            action = np.clip(np.asarray(action, np.float64).reshape(self.num_envs), -1.0, 1.0)
            reward = (1.0 - np.abs(action - self.targets[self.colour])).astype(np.float32)
        else:
            reward = (action == self.colour).astype(np.float32)
        self.t += 1
        self.colour = self.rng.integers(0, self.n, self.num_envs)
        return self._obs(False), reward, self.t >= self.length

    def collect(self, policy, episodes: int) -> dict[str, np.ndarray]:
        """Roll out `episodes` batches of episodes; returns a replay dict (num_envs * episodes, length + 1).
        policy(obs) -> actions; action[:, t] led to obs t (0 on the first step)."""
        chunks = []
        for _ in range(episodes):
            obs = self.reset()
            rows = {"rgb": [obs["rgb"]], "action": [self.noop()],
                    "reward": [np.zeros(self.num_envs, np.float32)], "is_first": [obs["is_first"]]}
            done = False
            while not done:
                action = policy(obs)
                obs, reward, done = self.step(action)
                for key, value in (("rgb", obs["rgb"]), ("action", action), ("reward", reward),
                                   ("is_first", obs["is_first"])):
                    rows[key].append(value)
            chunks.append({k: np.stack(v, 1) for k, v in rows.items()})
        data = {k: np.concatenate([c[k] for c in chunks]) for k in chunks[0]}
        data["is_terminal"] = np.zeros_like(data["is_first"])
        return data
