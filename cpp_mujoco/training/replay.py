"""Preallocated numpy replay of per-env step streams, sampled as fixed-length sequences.

Layout: one ring buffer per env, every field an array of shape (num_envs, capacity_per_env, ...).
`add` writes one step for all envs at once (arrays with a leading num_envs axis), so there are no
per-step Python objects. A step record is the agent's batch contract (see cpp_mujoco/agent/agent.py):
obs keys, "action" (the action that led to this obs), "reward" (received on arriving here),
"is_first", "is_terminal", plus any extra fields an agent declares (`extra_fields`).

Sampling returns (B, T, ...) windows of consecutive steps of one env. Every episode in a stream
starts with is_first=True (the driver guarantees it, also after a resume), so a window may run
across an episode boundary only where is_first marks it; a window never crosses the ring's seam
between the newest and the oldest step.

With `rewarded_fraction > 0` that share of every batch is drawn from windows that hold a step with
a nonzero reward (the rewarded step at a uniform position in the window), the rest uniformly; until
the first reward arrives the whole batch is uniform. On a sparse task the few successes of early
training are otherwise in about one batch of twenty. The batch then also holds "loss_mask" (B, T),
importance weights (uniform / mixture sampling probability of each window) ** `rewarded_beta`,
self-normalised by the world model's masked means: at beta 1 the model's losses are those of uniform
replay; at 0 the batch is unweighted, and the reward head learns the oversampled reward rate as a
positive reward on every step (docs/decisions.md "`rewarded_fraction`").

Extensions that label steps after the fact (LS-Imagine's jump labels resolve when later steps
arrive) keep the flat index `add` returns and write with `set(key, index, value)`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from cpp_mujoco.core.actions import ActionSpec

MAX_CAPACITY = 1_000_000
CHUNK_STEPS = 1024   # positions of a stream per file on disk (training.replay_files); `dirty` tracks them


@dataclass
class ReplayConfig:
    """The `replay` section of a run's config."""

    capacity: int | None = None
    """Steps kept; None: the run's steps (at least 1,000, at most 1M)."""
    rewarded_fraction: float = 0.0
    """Share of each batch drawn around rewarded steps (0: uniform, DreamerV3)."""
    rewarded_beta: float = 1.0
    """Importance-weight exponent of those batches (1: uniform replay's losses)."""

    def __post_init__(self):
        if self.capacity is not None and self.capacity < 1:
            raise ValueError(f"replay.capacity must be >= 1, got {self.capacity}")
        for name in ("rewarded_fraction", "rewarded_beta"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"replay.{name} must be in [0, 1], got {getattr(self, name)}")

    def resolved(self, steps: int) -> "ReplayConfig":
        capacity = self.capacity if self.capacity is not None else int(min(max(steps, 1_000), MAX_CAPACITY))
        return ReplayConfig(capacity, self.rewarded_fraction, self.rewarded_beta)

Spec = dict[str, tuple[tuple[int, ...], Any]]  # key -> (shape of one step, dtype)

_STEP_FIELDS: Spec = {
    "reward": ((), np.float32),
    "is_first": ((), np.bool_),
    "is_terminal": ((), np.bool_),
}


def base_fields(actions: ActionSpec) -> Spec:
    """The fields every step record has: "action" (an index or a vector, by the action space),
    "reward", "is_first" and "is_terminal"."""
    return {"action": actions.field, **_STEP_FIELDS}


class Replay:
    def __init__(self, spec: Spec, capacity: int, num_envs: int, length: int, seed: int = 0,
                 rewarded_fraction: float = 0.0, rewarded_beta: float = 1.0):
        for name, value in (("rewarded_fraction", rewarded_fraction), ("rewarded_beta", rewarded_beta)):
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {value}")
        self.rewarded_fraction, self.rewarded_beta = rewarded_fraction, rewarded_beta
        self.spec = {k: (tuple(s), np.dtype(d)) for k, (s, d) in spec.items()}
        self.num_envs = num_envs
        self.cap = max(int(np.ceil(capacity / num_envs)), length)  # steps per env stream
        self.length = length
        self.data = {k: np.zeros((num_envs, self.cap, *s), d) for k, (s, d) in self.spec.items()}
        self.pos = np.zeros(num_envs, np.int64)    # next write position per stream
        self.count = np.zeros(num_envs, np.int64)  # valid steps per stream (<= cap)
        self.total = 0                             # steps ever added
        self.rng = np.random.default_rng(seed)
        # (stream, slot of CHUNK_STEPS positions) changed since the last write to disk.
        self.dirty = np.ones((num_envs, -(-self.cap // CHUNK_STEPS)), bool)

    def __len__(self) -> int:
        return int(self.count.sum())

    # -- writing ------------------------------------------------------------------------------
    def add(self, step: dict[str, np.ndarray]) -> np.ndarray:
        """Append one step per env: every spec key, arrays with leading axis num_envs.
        Returns the flat index (env * cap + position) of each written step."""
        missing = set(self.spec) - set(step)
        if missing:
            raise KeyError(f"replay step misses fields {sorted(missing)}")
        envs = np.arange(self.num_envs)
        for k, arr in self.data.items():
            arr[envs, self.pos] = step[k]
        self.dirty[envs, self.pos // CHUNK_STEPS] = True
        index = envs * self.cap + self.pos
        self.pos = (self.pos + 1) % self.cap
        self.count = np.minimum(self.count + 1, self.cap)
        self.total += self.num_envs
        return index

    def set(self, key: str, index: np.ndarray, value: Any) -> None:
        """Overwrite `key` at flat indices returned by `add` (labels resolved later)."""
        index = np.asarray(index)
        self.data[key][index // self.cap, index % self.cap] = value
        self.dirty[index // self.cap, (index % self.cap) // CHUNK_STEPS] = True

    def stream(self, env: int, length: int | None = None) -> np.ndarray:
        """Positions of env's newest `length` steps (default: all valid ones) in the order they
        were written, oldest first."""
        n = int(self.count[env]) if length is None else length
        return (self.pos[env] - n + np.arange(n)) % self.cap

    # -- sampling -----------------------------------------------------------------------------
    def can_sample(self) -> bool:
        return bool((self.count >= self.length).any())

    def sample(self, batch: int, length: int | None = None) -> dict[str, np.ndarray]:
        """`batch` windows of `length` consecutive steps: `rewarded_fraction` of them around
        rewarded steps, the rest uniformly over all valid windows."""
        length = length or self.length
        starts = np.maximum(self.count - length + 1, 0)  # valid window starts per stream
        if starts.sum() == 0:
            raise ValueError(f"replay has no sequence of length {length} yet ({len(self)} steps)")
        # Oldest step of a stream: 0 until it wraps, then the write position.
        oldest = np.where(self.count == self.cap, self.pos, 0)
        rewarded = self._rewarded_windows(int(round(batch * self.rewarded_fraction)), length, oldest)
        uniform = batch - len(rewarded[0])
        env = self.rng.choice(self.num_envs, size=uniform, p=starts / starts.sum())
        offset = (self.rng.random(uniform) * starts[env]).astype(np.int64)
        env, offset = np.concatenate([env, rewarded[0]]), np.concatenate([offset, rewarded[1]])
        t = (oldest[env, None] + offset[:, None] + np.arange(length)) % self.cap
        out = {k: arr[env[:, None], t] for k, arr in self.data.items()}
        if self.rewarded_fraction > 0:
            out["loss_mask"] = self._importance_weights(out["reward"], len(rewarded[0]) / batch, int(starts.sum()),
                                                        rewarded[2], self.rewarded_beta)
        return out

    @staticmethod
    def _importance_weights(reward: np.ndarray, fraction: float, windows: int, rewarded_steps: int,
                            beta: float) -> np.ndarray:
        """(B, T) weights (u / q) ** beta of each window: u = 1 / windows (uniform), q = (1 - fraction) u
        + fraction m / (rewarded_steps * T) for a window holding m rewarded steps (each picked with
        probability 1 / rewarded_steps, then one of T positions; the clipping at a stream's ends is
        neglected). Scaled to mean 1 over the batch."""
        length = reward.shape[1]
        held = (reward != 0).sum(1)
        q = (1.0 - fraction) / windows + fraction * held / (max(rewarded_steps, 1) * length)
        w = ((1.0 / windows) / q) ** beta
        return np.repeat((w / w.mean()).astype(np.float32)[:, None], length, 1)

    def _rewarded_windows(self, n: int, length: int, oldest: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """(env, offset from the oldest step) of `n` windows, each holding a step whose reward is
        nonzero, and how many such steps there are to pick from; none while no stream of `length`
        steps holds one."""
        none = (np.zeros(0, np.int64), np.zeros(0, np.int64), 0)
        if n == 0:
            return none
        env, pos = np.nonzero(self.data["reward"] != 0)
        age = (pos - oldest[env]) % self.cap       # position counted from the oldest step
        keep = (age < self.count[env]) & (self.count[env] >= length)
        if not keep.any():
            return none
        pick = self.rng.integers(int(keep.sum()), size=n)
        env, age = env[keep][pick], age[keep][pick]
        offset = np.clip(age - self.rng.integers(length, size=n), 0, self.count[env] - length)
        return env, offset, int(keep.sum())

    def recent(self, env: int, length: int) -> dict[str, np.ndarray]:
        """The newest `length` steps of one stream (1, length, ...)."""
        t = self.stream(env, length)
        return {k: arr[env][t][None] for k, arr in self.data.items()}

    # -- checkpoints --------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Plain arrays; only the filled part of each stream is stored (in ring order)."""
        n = int(self.count.max())
        return {"data": {k: arr[:, :n] for k, arr in self.data.items()}, "pos": self.pos.copy(),
                "count": self.count.copy(), "total": self.total, "cap": self.cap,
                "rng": self.rng.bit_generator.state}

    def extend(self, state: dict[str, Any]) -> int:
        """Append another replay's steps (its `state_dict`, e.g. a curriculum stage's checkpoint)
        after this one's, stream by stream and oldest first; keeps the newest `cap` of each stream
        when they do not all fit. Returns the steps added. The next step this run writes starts an
        episode (the driver marks is_first), so no window joins the two runs' episodes unmarked."""
        fields = {k: (tuple(v.shape[2:]), v.dtype) for k, v in state["data"].items()}
        if fields != self.spec or len(state["count"]) != self.num_envs:
            raise ValueError(f"replay to extend from does not fit: {len(state['count'])} streams of fields "
                             f"{fields}, this replay has {self.num_envs} of {self.spec}")
        added = 0
        for env, (count, pos) in enumerate(zip(state["count"], state["pos"])):
            oldest = pos if count == state["cap"] else 0
            src = (oldest + np.arange(count)) % state["cap"]
            src = src[-self.cap:]  # the newest, where they do not all fit
            dst = (self.pos[env] + np.arange(len(src))) % self.cap
            for k, arr in self.data.items():
                arr[env, dst] = state["data"][k][env, src]
            self.pos[env] = (self.pos[env] + len(src)) % self.cap
            self.count[env] = min(self.count[env] + len(src), self.cap)
            added += len(src)
        self.dirty[:] = True
        self.total += added
        return added

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if int(state["cap"]) != self.cap or set(state["data"]) != set(self.data):
            raise ValueError(f"replay checkpoint does not fit: capacity {state['cap']} vs {self.cap}, "
                             f"fields {sorted(state['data'])} vs {sorted(self.data)}")
        for k, arr in self.data.items():
            saved = state["data"][k]
            arr[:, :saved.shape[1]] = saved
        self.pos[:] = state["pos"]
        self.count[:] = state["count"]
        self.total = int(state["total"])
        self.rng.bit_generator.state = state["rng"]
        self.dirty[:] = True
