"""What every layer needs to know of an env's action space, in one place.

Two kinds are supported, as in DreamerV3:
  discrete    `Discrete(n)`: an action is an int64 index; the world model reads it as a one-hot;
  continuous  a 1-D `Box` bounded by [-1, 1] on every dimension (what dm_control's suite
              exposes): an action is a float32 vector; the world model reads it as it is.
A Box with other bounds is refused with the fix (gymnasium's `RescaleAction` wrapper), so that the
actor's range (tanh means, samples clipped to [-1, 1]) always covers the env's.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np


@dataclass(frozen=True)
class ActionSpec:
    continuous: bool
    size: int   # discrete: the number of actions; continuous: the number of dimensions

    @staticmethod
    def of(space: gym.Space) -> ActionSpec:
        """The spec of `space`; a clear ValueError for a space the agent core cannot act in."""
        if isinstance(space, gym.spaces.Discrete):
            if int(space.start) != 0:
                raise ValueError(f"a Discrete action space must start at 0, got start={space.start}")
            return ActionSpec(False, int(space.n))
        if isinstance(space, gym.spaces.Box):
            if len(space.shape) != 1:
                raise ValueError(f"a continuous action space must be 1-D, got shape {space.shape}")
            if not (np.all(space.low == -1.0) and np.all(space.high == 1.0)):
                raise ValueError(f"a continuous action space must be bounded by [-1, 1] (got low={space.low}, "
                                 f"high={space.high}); wrap the env in gymnasium.wrappers.RescaleAction(env, -1, 1)")
            return ActionSpec(True, int(space.shape[0]))
        raise ValueError(f"unsupported action space {space}; expected Discrete(n) or a 1-D Box in [-1, 1]")

    @property
    def field(self) -> tuple[tuple[int, ...], type]:
        """(shape, dtype) of one step's action in the replay."""
        return ((self.size,), np.float32) if self.continuous else ((), np.int64)

    def noop(self, batch: int) -> np.ndarray:
        """The action recorded on the first step of an episode (no action led there)."""
        shape, dtype = self.field
        return np.zeros((batch, *shape), dtype)

    def random(self, rng: np.random.Generator, batch: int) -> np.ndarray:
        """Uniformly random actions (the prefill's), (batch,) indices or (batch, size) vectors."""
        if self.continuous:
            return rng.uniform(-1.0, 1.0, (batch, self.size)).astype(np.float32)
        return rng.integers(self.size, size=batch)

    def check(self, action: np.ndarray, batch: int) -> np.ndarray:
        """`action` as the replay stores it, for `batch` envs; a clear ValueError on a wrong shape."""
        shape, dtype = self.field
        action = np.asarray(action)
        if action.shape != (batch, *shape):
            kind = f"{self.size}-dim float vectors" if self.continuous else f"int indices < {self.size}"
            raise ValueError(f"expected actions of shape {(batch, *shape)} ({kind}), got {action.shape}")
        return action.astype(dtype, copy=False)
