"""DMIS: the dual-memory integration system (paper Sec. 3.4, Eqs. 4-7; Appendix A.2, Eqs. 19-22).

* :class:`WorkingMemory` - the last K steps (f(o), a, r) of the current episode (Eq. 5) with the
  softmax-cosine attention read-out (Eq. 6).  Cleared every episode.
* :class:`EpisodicMemory` - surprising steps (f(o), a, r, s, phi) kept across the episodes of the run
  (Eq. 7), written when s_t > tau_t (Eqs. 19-20), bounded (lowest surprise evicted), retrieved top-K_r
  by Eq. 21-22.  Not cleared per episode.
* :class:`DualMemory` - both, for one env, plus the memory context vector c fed to actor and critic
  (Eq. 14).  Several DualMemory objects may share one EpisodicMemory (see ``CognitionBatch``).
* :class:`FeatureRows` - the episodic memory's f(o) rows, in fixed blocks: the cosines of a query are
  one fixed-shape gemv per block, a fork (:meth:`EpisodicMemory.fork`, an evaluation episode's memory)
  reads the run's blocks and copies one only before writing into it, and the queries of several
  memories that read the same blocks can be computed in one pass over them (:meth:`FeatureRows.queue`).

Per env step, with f = f(o_t) (unit-norm feature, see ``features.py``)::

    cos = mem.cosines(f)                 # cosine to every eligible episodic memory (cached, reuse it)
    msim = mem.max_similarity(cos)       # Progress term of Eq. 15 (None when nothing eligible)
    ...  phase phi_t from PACC ...
    c = mem.context(f, phi_t, cos)       # (context_dim,) float32; zeros when DMIS is disabled
    ...  the policy picks a_t ...
    mem.write(f, a_t, r_t, s_t, phi_t)   # working memory push + Eq. 7 episodic write

Context vector layout (A = action dim), size ``context_dim(A) = 2 A + 8`` whatever the feature
dim (docs/cpp.md "Context vector c")::

    [0]               mean e.r of the retrieved memories R_t (Eq. 22)
    [1, 4)            phase mix of R_t: fraction of retrieved memories in explore / approach / complete
    [4]               mean cos(f(o_t), f(e.o)) over R_t: how familiar the situation is
    [5, 5+A)          action mix of R_t: what was done in the similar situations
    [5+A]             |R_t| / K_r: how full the retrieval was
    [6+A, 6+2A)       working-memory read-out sum_k alpha_k a_{t-k}          (Eq. 6 weights)
    [6+2A]            working-memory read-out sum_k alpha_k r_{t-k}
    [7+2A]            working-memory read-out sum_k alpha_k cos(f(o_t), f(o_{t-k})): how much o_t
                      repeats the recent steps

Every block is 0 when its memory is empty.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Optional

import numpy as np

from .phase import phase_index

__all__ = ["MemoryConfig", "WorkingMemory", "EpisodicMemory", "DualMemory", "surprise",
           "observation_rmse", "working_memory_attention", "retrieval_scores", "context_dim",
           "context_layout"]


@dataclass
class MemoryConfig:
    enabled: bool = True
    """False for cpp_no_dmis: nothing is written, context() returns zeros, no Progress term."""
    working_capacity: int = 20
    """K of Eq. 5 (Table 5)."""
    attention_temperature: float = 1.0
    """alpha_k proportional to exp(cos / T); T = 1 is the literal Eq. 6."""
    episodic_capacity: int = 5000
    """Bound on the episodic memory (paper: unspecified); at capacity the lowest surprise is evicted."""
    tau_0: float = 0.3
    """Initial surprise threshold tau_0 (Table 5's tau_base)."""
    tau_beta: float = 0.9
    """beta of Eq. 20."""
    surprise_window: int = 50
    """K_s of Eq. 20: the median is over the last K_s surprise values (before this step's)."""
    retrieve_k: int = 5
    """K_r of Eq. 22."""
    gamma: float = 0.7
    """gamma of Eq. 21: weight of the cosine term against the same-phase indicator."""
    recency_exclusion: int = 20
    """Memories written in the last N steps of the *current* episode are skipped by retrieval and by
    the Progress max-cosine (they are the working memory's business and their cosine to o_t is ~1).
    0 = literal Eqs. 15 / 22 (every memory is eligible)."""
    progress_similarity: str = "max_cos"
    """The memory term of Eq. 15: "max_cos", the literal max_e cos(f(o_t), f(e.o)); or
    "reward_weighted", max_e cos(f(o_t), f(e.o)) * clip(e.r, 0, 1), similarity to memories that
    carried a cognitive reward (the literal term is ~0.6 in every phase: docs/decisions.md,
    "PACC calibration")."""

    def __post_init__(self):
        if self.progress_similarity not in PROGRESS_SIMILARITIES:
            raise ValueError(f"unknown progress_similarity {self.progress_similarity!r}; "
                             f"valid: {', '.join(PROGRESS_SIMILARITIES)}")


PROGRESS_SIMILARITIES = ("max_cos", "reward_weighted")


# --------------------------------------------------------------------- pure helpers
def observation_rmse(obs: np.ndarray, obs_pred: np.ndarray, batch: bool = False) -> np.ndarray | float:
    """epsilon_o of Eqs. 9 / 19 / 23: RMSE between o_t and o_hat_t on [0, 1] pixels
    (docs/design.md "PACC, DMIS and UMPR").

    uint8 inputs are divided by 255.  ``batch=True``: the first axis is the env axis, returns (N,).
    """
    def unit(x):
        x = np.asarray(x)
        return x.astype(np.float64) / 255.0 if x.dtype == np.uint8 else x.astype(np.float64)
    o, p = unit(obs), unit(obs_pred)
    if o.shape != p.shape:
        raise ValueError(f"observation shapes differ: {o.shape} vs {p.shape}")
    d2 = (o - p) ** 2
    if batch:
        return np.sqrt(d2.reshape(d2.shape[0], -1).mean(axis=1))
    return float(np.sqrt(d2.mean()))


def surprise(reward: float, reward_pred: float, obs_error: float, phase_changed: bool) -> float:
    """Eq. 19: s_t = |r_t - r_hat_t| + epsilon_o + I[phi_t != phi_{t-1}]."""
    return abs(float(reward) - float(reward_pred)) + float(obs_error) + (1.0 if phase_changed else 0.0)


def working_memory_attention(cos: np.ndarray, temperature: float = 1.0) -> np.ndarray:
    """Eq. 6: alpha(k) = exp(cos_k) / sum_j exp(cos_j) (softmax over the working-memory slots)."""
    z = np.asarray(cos, dtype=np.float64) / temperature
    if z.size == 0:
        return z
    z = np.exp(z - z.max())
    return z / z.sum()


def retrieval_scores(cos: np.ndarray, mem_phases: np.ndarray, phase: int, gamma: float) -> np.ndarray:
    """Eq. 21: gamma * cos(f(o_t), f(e.o)) + (1 - gamma) * I[phi_t = e.phi]."""
    return gamma * np.asarray(cos, dtype=np.float64) + (1.0 - gamma) * (np.asarray(mem_phases) == phase)


def context_dim(action_dim: int) -> int:
    """Size of the context vector c: 2 A + 8, independent of the feature dim."""
    return 2 * action_dim + 8


def context_layout(action_dim: int) -> dict:
    """Slices of the context vector, by name (see the module docstring)."""
    A = action_dim
    return {
        "retrieved_reward": slice(0, 1),
        "retrieved_phase_mix": slice(1, 4),
        "retrieved_similarity": slice(4, 5),
        "retrieved_action_mix": slice(5, 5 + A),
        "retrieved_fill": slice(5 + A, 6 + A),
        "wm_action": slice(6 + A, 6 + 2 * A),
        "wm_reward": slice(6 + 2 * A, 7 + 2 * A),
        "wm_similarity": slice(7 + 2 * A, 8 + 2 * A),
    }


def _action_vector(action, action_dim: int) -> np.ndarray:
    """int -> one-hot; vector -> float32 copy; None -> zeros (e.g. a terminal step)."""
    out = np.zeros(action_dim, dtype=np.float32)
    if action is None:
        return out
    a = np.asarray(action)
    if a.ndim == 0 and np.issubdtype(a.dtype, np.integer):
        idx = int(a)
        if not 0 <= idx < action_dim:
            raise ValueError(f"action index {idx} out of range for action_dim {action_dim}")
        out[idx] = 1.0
        return out
    a = a.astype(np.float32).reshape(-1)
    if a.shape[0] != action_dim:
        raise ValueError(f"action vector has size {a.shape[0]}, expected {action_dim}")
    return a


def _check(state: dict, key: str, shape: tuple, owner: str) -> np.ndarray:
    arr = np.asarray(state[key])
    if arr.shape != tuple(shape):
        raise ValueError(f"{owner} state '{key}' has shape {arr.shape}, expected {tuple(shape)} "
                         f"(feature dim / action dim / capacity differ from the checkpoint?)")
    return arr


# --------------------------------------------------------------------- working memory
class WorkingMemory:
    """Ring buffer of the last K (f(o), a, r) of the current episode (Eq. 5)."""

    def __init__(self, capacity: int, feature_dim: int, action_dim: int, temperature: float = 1.0):
        self.capacity, self.feature_dim, self.action_dim = int(capacity), int(feature_dim), int(action_dim)
        self.temperature = float(temperature)
        self.features = np.zeros((self.capacity, self.feature_dim), dtype=np.float32)
        self.actions = np.zeros((self.capacity, self.action_dim), dtype=np.float32)
        self.rewards = np.zeros(self.capacity, dtype=np.float64)
        self.size = 0
        self.head = 0  # next slot to write

    def clear(self) -> None:
        self.features[:] = 0
        self.actions[:] = 0
        self.rewards[:] = 0
        self.size = 0
        self.head = 0

    def push(self, feature: np.ndarray, action: np.ndarray, reward: float) -> None:
        self.features[self.head] = feature
        self.actions[self.head] = action
        self.rewards[self.head] = reward
        self.head = (self.head + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def attention(self, feature: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(cosines, alpha) over the filled slots, Eq. 6 (slot order does not matter for a softmax)."""
        if self.size == 0:
            return np.zeros(0), np.zeros(0)
        cos = _cos_rows(feature, self.features[:self.size])
        return cos, working_memory_attention(cos, self.temperature)

    def read(self, feature: np.ndarray) -> np.ndarray:
        """Attention read-out [sum alpha a, sum alpha r, sum alpha cos], size A + 2 (zeros if empty)."""
        out = np.zeros(self.action_dim + 2, dtype=np.float32)
        cos, alpha = self.attention(feature)
        if alpha.size:
            A, n = self.action_dim, alpha.size
            out[:A] = alpha @ self.actions[:n]
            out[A] = alpha @ self.rewards[:n]
            out[A + 1] = alpha @ cos
        return out

    def state_dict(self) -> dict:
        return {"features": self.features.copy(), "actions": self.actions.copy(),
                "rewards": self.rewards.copy(), "size": int(self.size), "head": int(self.head)}

    def load_state_dict(self, state: dict) -> None:
        o = "WorkingMemory"
        f = _check(state, "features", (self.capacity, self.feature_dim), o)
        a = _check(state, "actions", (self.capacity, self.action_dim), o)
        r = _check(state, "rewards", (self.capacity,), o)
        size, head = int(state["size"]), int(state["head"])
        if not (0 <= size <= self.capacity and 0 <= head < self.capacity):
            raise ValueError(f"{o} state size/head {size}/{head} invalid for capacity {self.capacity}")
        self.features[:] = f
        self.actions[:] = a
        self.rewards[:] = r
        self.size, self.head = size, head


def _cos_rows(feature: np.ndarray, bank: np.ndarray) -> np.ndarray:
    """Cosine of ``feature`` with each row of ``bank`` (rows of norm 0 give 0)."""
    f = np.asarray(feature, dtype=np.float32)
    nf = float(np.linalg.norm(f))
    nb = np.linalg.norm(bank, axis=1)
    denom = nb * nf
    dots = (bank @ f).astype(np.float64)
    return np.divide(dots, denom, out=np.zeros_like(dots), where=denom > 1e-8)


# --------------------------------------------------------------------- f(o) rows
ROW_BLOCK_FLOATS = 1 << 16
"""Floats per block of :class:`FeatureRows` (256 KiB): small enough that OpenBLAS runs a block's gemv on
one thread (its threads make a 46 MB gemv several times slower on a busy 2-core CPU) and that a
fork's copy on write copies little; large enough that a query is a few hundred gemv calls, all
inside one numpy call."""
QUERY_CHUNK_BLOCKS = 4
"""Blocks a batch of queued queries goes through at a time (:meth:`FeatureRows.queue`): 1 MiB, which
stays in cache while every query of the batch reads it."""


class FeatureRows:
    """The f(o) rows of an episodic memory by slot, stored in blocks of ``rows_per_block`` rows.

    The dot products of a query with the rows (:meth:`dots`) are one gemv per block, every block of the
    same shape, so a row's value depends only on its contents, its place in its block and the query:
    not on how many rows are filled, on which store holds the block, or on which other queries are
    computed with it. So the two ways below give the bits of a plain store holding the same rows:

    * a fork (:meth:`fork`) reads its parent's blocks without copying them and copies a block into
      storage of its own before its first write into it (copy on write), or all blocks once its own
      would cost more than its share of the parent's pass; its parent must not change while forks
      read it (EpisodicMemory.fork forks a frozen snapshot, :meth:`frozen`);
    * queries queued on the same store (:meth:`queue`, a fork queues on its parent) are computed
      together on the first :meth:`dots` that asks for one of them, block chunk by block chunk, each
      query's gemv calls exactly those :meth:`dots` makes for it alone.
    """

    def __init__(self, capacity: int, dim: int, parent: Optional["FeatureRows"] = None):
        self.capacity, self.dim = int(capacity), int(dim)
        self.rows_per_block = max(1, ROW_BLOCK_FLOATS // self.dim)
        self.num_blocks = -(-self.capacity // self.rows_per_block)
        # A fork's blocks are the ones it copied, in copy order; np.zeros is calloc'd: no memory is
        # touched until a block is copied in.
        self._blocks = np.zeros((self.num_blocks, self.rows_per_block, self.dim), np.float32)
        self._parent = parent
        self.filled = parent.filled if parent is not None else 0   # 1 + the highest slot written: rows after are 0
        self.version = 0       # counts writes: a frozen snapshot is current while it is unchanged
        self._copy_ids: list[int] = []                        # forks: block of self._blocks[k]
        self._copy_at = np.full(self.num_blocks, -1, np.int64)   # forks: block -> k, -1: the parent's
        self._pending: dict[bytes, np.ndarray] = {}   # queued queries, not yet computed
        self._done: dict[bytes, np.ndarray] = {}      # the latest batch's block dots, by query
        self.sharing = 1   # queries in the latest pass over these rows (a batch of forks' queries, or 1)

    # ------------------------------------------------------------ copies
    def frozen(self) -> "FeatureRows":
        """A read-only copy of these rows, for forks to read."""
        out = FeatureRows(self.capacity, self.dim)
        out._blocks = self.array_blocks()
        out._blocks.flags.writeable = False
        out.filled = self.filled
        return out

    def fork(self) -> "FeatureRows":
        """Rows equal to these that read this store's blocks and copy a block before writing it."""
        if self._blocks.flags.writeable:
            raise ValueError("FeatureRows.fork: fork a frozen() snapshot; these rows may still change")
        return FeatureRows(self.capacity, self.dim, parent=self)

    def array_blocks(self) -> np.ndarray:
        """All blocks as one (num_blocks, rows_per_block, dim) array (a copy; rows from `filled` on
        are zero, and only the blocks in use are copied into a calloc'd array)."""
        out = np.zeros(self._blocks.shape, np.float32)
        source = self._blocks if self._parent is None else self._parent._blocks
        used = -(-(self.filled if self._parent is None else self._parent.filled) // self.rows_per_block)
        out[:used] = source[:used]
        if self._copy_ids:
            out[self._copy_ids] = self._blocks[:len(self._copy_ids)]
        return out

    def array(self) -> np.ndarray:
        """The rows as a (capacity, dim) array: a read-only view, or for a fork a copy."""
        if self._parent is None:
            out = self._blocks.reshape(-1, self.dim)[:self.capacity]
            out = out.view()
            out.flags.writeable = False
            return out
        return self.array_blocks().reshape(-1, self.dim)[:self.capacity]

    # ------------------------------------------------------------ write
    def _writable_block(self, b: int) -> np.ndarray:
        if self._parent is None:
            return self._blocks[b]
        k = int(self._copy_at[b])
        if k < 0:   # copy on write
            k = len(self._copy_ids)
            self._blocks[k] = self._parent._blocks[b]
            self._copy_ids.append(b)
            self._copy_at[b] = k
            # A fork's cosines cost its share of the parent's pass plus a pass over its own blocks; past
            # 1 - 1/sharing of the blocks in use a copy of all of them is cheaper (a fork alone copies
            # them at its first write: what a deep copy costs, paid only by an episode that writes).
            in_use = max(-(-self.filled // self.rows_per_block), b + 1)
            if len(self._copy_ids) > (1.0 - 1.0 / self._parent.sharing) * in_use:
                self._detach()
                return self._blocks[b]
        return self._blocks[k]

    def _detach(self) -> None:
        """Become a plain store holding all rows (the same bits: the same blocks)."""
        self._blocks = self.array_blocks()
        self._parent, self._copy_ids = None, []
        self._copy_at[:] = -1

    def __setitem__(self, slot: int, feature: np.ndarray) -> None:
        b, r = divmod(int(slot), self.rows_per_block)
        self._writable_block(b)[r] = feature
        self.filled = max(self.filled, int(slot) + 1)
        self.version += 1
        self._pending.clear()
        self._done.clear()

    def row(self, slot: int) -> np.ndarray:
        """The stored row of a slot (a view; read it, do not write it)."""
        b, r = divmod(int(slot), self.rows_per_block)
        if self._parent is not None and self._copy_at[b] < 0:
            return self._parent._blocks[b, r]
        return self._blocks[b if self._parent is None else int(self._copy_at[b]), r]

    def load(self, rows: np.ndarray, filled: int) -> None:
        """Replace every row with ``rows`` (capacity, dim), slots [0, filled) in use."""
        if self._parent is not None or not self._blocks.flags.writeable:
            raise ValueError("FeatureRows.load: a fork or a frozen snapshot is not loaded into")
        self._blocks.reshape(-1, self.dim)[:self.capacity] = rows
        nonzero = np.flatnonzero(np.asarray(rows).any(axis=1))   # rows from `filled` on must be zero
        self.filled = max(int(filled), int(nonzero[-1]) + 1 if nonzero.size else 0)
        self.version += 1
        self._pending.clear()
        self._done.clear()

    # ------------------------------------------------------------ read
    def queue(self, feature: np.ndarray) -> None:
        """Announce a query that a :meth:`dots` will ask for soon: the queries queued until then are
        computed in one pass over the blocks (a fork queues on its parent, whose blocks it reads)."""
        if self._parent is not None:
            self._parent.queue(feature)
            return
        f = np.ascontiguousarray(feature, dtype=np.float32).reshape(-1)
        if self._done:   # a new batch begins
            self._done.clear()
        self._pending.setdefault(f.tobytes(), f)

    def _own_dots(self, f: np.ndarray) -> np.ndarray:
        """(blocks in use, rows_per_block) dots of this store's own blocks (no fork's copies)."""
        nb = -(-self.filled // self.rows_per_block)
        key = f.tobytes()
        if key in self._pending:
            queries = list(self._pending.values())
            out = [np.empty((nb, self.rows_per_block), np.float32) for _ in queries]
            for start in range(0, nb, QUERY_CHUNK_BLOCKS):
                stop = min(start + QUERY_CHUNK_BLOCKS, nb)
                for q, o in zip(queries, out):
                    np.matmul(self._blocks[start:stop], q, out=o[start:stop])
            self._done = dict(zip(self._pending, out))
            self._pending.clear()
            self.sharing = len(queries)
        done = self._done.get(key)
        if done is None:
            self.sharing = 1
            done = self._blocks[:nb] @ f
        return done

    def dots(self, feature: np.ndarray) -> np.ndarray:
        """(filled,) float32 dot products of ``feature`` with the rows of slots [0, filled)."""
        f = np.ascontiguousarray(feature, dtype=np.float32).reshape(-1)
        if self._parent is None:
            return self._own_dots(f).reshape(-1)[:self.filled]
        nb = -(-self.filled // self.rows_per_block)
        out = np.zeros((nb, self.rows_per_block), np.float32)
        base = self._parent._own_dots(f)
        out[:len(base)] = base
        if self._copy_ids:   # the blocks this fork wrote into
            out[self._copy_ids] = self._blocks[:len(self._copy_ids)] @ f
        return out.reshape(-1)[:self.filled]


# --------------------------------------------------------------------- episodic memory
SLOT_ARRAYS = ("norms", "actions", "rewards", "surprises", "phases", "owners", "episodes", "steps", "orders")
"""EpisodicMemory's per-slot arrays besides the f(o) rows (small: copied whole by a fork)."""


class EpisodicMemory:
    """Bounded store of surprising experiences, kept for the whole run (Eq. 7, Eqs. 19-22)."""

    def __init__(self, cfg: MemoryConfig, feature_dim: int, action_dim: int):
        self.cfg = cfg
        self.capacity, self.feature_dim, self.action_dim = int(cfg.episodic_capacity), int(feature_dim), int(action_dim)
        C = self.capacity
        self.rows = FeatureRows(C, self.feature_dim)  # f(e.o) by slot
        self.norms = np.zeros(C, dtype=np.float64)   # ||f(e.o)||, kept so a query is one pass over the rows
        self.actions = np.zeros((C, self.action_dim), dtype=np.float32)
        self.rewards = np.zeros(C, dtype=np.float64)
        self.surprises = np.zeros(C, dtype=np.float64)
        self.phases = np.zeros(C, dtype=np.int8)
        self.owners = np.zeros(C, dtype=np.int64)    # which DualMemory (env) wrote it
        self.episodes = np.zeros(C, dtype=np.int64)  # that writer's episode counter
        self.steps = np.zeros(C, dtype=np.int64)     # that writer's step within the episode
        self.orders = np.zeros(C, dtype=np.int64)    # insertion order over the run (oldest = smallest)
        self.size = 0
        self.writes = 0
        self.tau = float(cfg.tau_0)
        self.recent_surprise: deque = deque(maxlen=cfg.surprise_window)
        self._snapshot: FeatureRows | None = None   # the rows as the latest fork() froze them
        self._snapshot_version = -1                   # rows.version when they were frozen

    @property
    def features(self) -> np.ndarray:
        """f(e.o) of every slot, (capacity, feature_dim) float32, read-only."""
        return self.rows.array()

    def fork(self) -> "EpisodicMemory":
        """A copy of this memory that stores and computes what ``copy.deepcopy(self)`` would, bit for
        bit, without copying the f(o) rows for each copy: forks read one frozen snapshot of them, taken
        at the first fork after the rows last changed, and each copies a block of rows only before its
        first write into it (FeatureRows). Nothing a fork does reaches this memory. Evaluation episodes
        each get one (CognitionBatch.for_evaluation); the snapshot stays with this memory for the next."""
        if self._snapshot is None or self._snapshot_version != self.rows.version:
            self._snapshot, self._snapshot_version = self.rows.frozen(), self.rows.version
        out = EpisodicMemory(self.cfg, self.feature_dim, self.action_dim)
        out.rows = self._snapshot.fork()
        for k in SLOT_ARRAYS:
            getattr(out, k)[:] = getattr(self, k)
        out.size, out.writes, out.tau = self.size, self.writes, self.tau
        out.recent_surprise.extend(self.recent_surprise)
        return out

    def update_threshold(self) -> float:
        """Eq. 20: tau_t = beta tau_{t-1} + (1 - beta) median({s_{t-k}}_{k=1..K_s}).

        The median is over the previous K_s surprises (this step's s_t is not among them); with no
        history yet, tau stays tau_0.
        """
        if self.recent_surprise:
            med = float(np.median(np.fromiter(self.recent_surprise, dtype=np.float64)))
            self.tau = self.cfg.tau_beta * self.tau + (1.0 - self.cfg.tau_beta) * med
        return self.tau

    def offer(self, feature, action_vec, reward, s, phase, owner=0, episode=0, step=0) -> bool:
        """One step's Eq. 7: update tau_t, store the experience if s_t > tau_t; returns whether stored."""
        tau = self.update_threshold()
        self.recent_surprise.append(float(s))
        if not s > tau:
            return False
        return self.insert(feature, action_vec, reward, s, phase, owner, episode, step)

    def insert(self, feature, action_vec, reward, s, phase, owner=0, episode=0, step=0) -> bool:
        """Store unconditionally, evicting the lowest surprise (oldest among ties) when full.

        A new experience whose surprise is below every stored one is itself the lowest: it is dropped.
        """
        if self.size < self.capacity:
            i = self.size
            self.size += 1
        else:
            s_min = self.surprises.min()
            if s < s_min:
                return False
            ties = np.flatnonzero(self.surprises == s_min)
            i = int(ties[np.argmin(self.orders[ties])])
        self.rows[i] = feature
        self.norms[i] = float(np.linalg.norm(self.rows.row(i)))
        self.actions[i] = action_vec
        self.rewards[i] = reward
        self.surprises[i] = s
        self.phases[i] = phase
        self.owners[i], self.episodes[i], self.steps[i] = owner, episode, step
        self.orders[i] = self.writes
        self.writes += 1
        return True

    def eligible(self, owner: int, episode: int, step: int) -> np.ndarray:
        """Slot indices usable by (owner, episode, step): all filled slots except that writer's own
        last ``recency_exclusion`` steps of the current episode."""
        n = self.size
        idx = np.arange(n)
        N = self.cfg.recency_exclusion
        if N <= 0 or n == 0:
            return idx
        recent = (self.owners[:n] == owner) & (self.episodes[:n] == episode) & (self.steps[:n] >= step - N)
        return idx if not recent.any() else idx[~recent]

    def cosines_all(self, feature: np.ndarray) -> np.ndarray:
        """cos(f, f(e.o)) for every filled slot (rows of norm 0 give 0): one pass over the rows."""
        n = self.size
        f = np.asarray(feature, dtype=np.float32).reshape(-1)
        dots = self.rows.dots(f)[:n].astype(np.float64)
        denom = self.norms[:n] * float(np.linalg.norm(f))
        return np.divide(dots, denom, out=np.zeros(n), where=denom > 1e-8)

    def state_dict(self) -> dict:
        return {
            "features": self.features.copy(), **{k: getattr(self, k).copy() for k in SLOT_ARRAYS},
            "size": int(self.size), "writes": int(self.writes), "tau": float(self.tau),
            "recent_surprise": np.asarray(self.recent_surprise, dtype=np.float64),
        }

    def load_state_dict(self, state: dict) -> None:
        o, C, D, A = "EpisodicMemory", self.capacity, self.feature_dim, self.action_dim
        arrays = {"features": (C, D), "norms": (C,), "actions": (C, A), "rewards": (C,), "surprises": (C,), "phases": (C,),
                  "owners": (C,), "episodes": (C,), "steps": (C,), "orders": (C,)}
        checked = {k: _check(state, k, shp, o) for k, shp in arrays.items()}
        size = int(state["size"])
        rs = np.asarray(state["recent_surprise"], dtype=np.float64).reshape(-1)
        if not 0 <= size <= C:
            raise ValueError(f"{o} state size {size} invalid for capacity {C}")
        if rs.shape[0] > self.cfg.surprise_window:
            raise ValueError(f"{o} state has {rs.shape[0]} recent surprises, window is {self.cfg.surprise_window}")
        self.rows.load(checked.pop("features"), size)
        for k, v in checked.items():
            getattr(self, k)[:] = v
        self.size, self.writes, self.tau = size, int(state["writes"]), float(state["tau"])
        self.recent_surprise.clear()
        self.recent_surprise.extend(float(x) for x in rs)


# --------------------------------------------------------------------- both, one env
class DualMemory:
    """m_t = (W_t, E_t) of Eq. 4 for one env; ``episodic`` may be shared with other envs."""

    def __init__(self, cfg: MemoryConfig | None, feature_dim: int, action_dim: int,
                 episodic: Optional[EpisodicMemory] = None, owner: int = 0):
        self.cfg = cfg or MemoryConfig()
        self.feature_dim, self.action_dim = int(feature_dim), int(action_dim)
        self.working = WorkingMemory(self.cfg.working_capacity, feature_dim, action_dim,
                                     self.cfg.attention_temperature)
        self.episodic = episodic if episodic is not None else EpisodicMemory(self.cfg, feature_dim, action_dim)
        self.owner = int(owner)
        self.episode = 0  # episodes started by this env
        self.t = 0        # steps written in the current episode
        self.last_retrieved = np.zeros(0, dtype=np.int64)  # slot indices of R_t (for the viewer)
        self.last_scores = np.zeros(0)
        self.last_stored = False

    @property
    def context_dim(self) -> int:
        return context_dim(self.action_dim)

    def reset(self) -> None:
        """Start of an episode: clear the working memory; the episodic memory is kept."""
        self.working.clear()
        self.episode += 1
        self.t = 0
        self.last_retrieved = np.zeros(0, dtype=np.int64)
        self.last_scores = np.zeros(0)

    # ------------------------------------------------------------ read
    def cosines(self, feature: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(eligible slot indices, their cos(f(o_t), f(e.o)))."""
        if not self.cfg.enabled:
            return np.zeros(0, dtype=np.int64), np.zeros(0)
        idx = self.episodic.eligible(self.owner, self.episode, self.t)
        if idx.size == 0:
            return idx, np.zeros(0)
        cos = self.episodic.cosines_all(feature)
        return idx, (cos if idx.size == cos.size else cos[idx])

    def max_similarity(self, cos: tuple[np.ndarray, np.ndarray]) -> Optional[float]:
        """The memory term of Eq. 15 (``cfg.progress_similarity``); None when nothing is eligible."""
        idx, c = cos
        if not c.size:
            return None
        if self.cfg.progress_similarity == "reward_weighted":
            c = c * np.clip(self.episodic.rewards[idx], 0.0, 1.0)
        return float(c.max())

    def retrieve(self, feature: np.ndarray, phase, cos=None) -> tuple[np.ndarray, np.ndarray]:
        """Eqs. 21-22: the top-K_r slot indices by sim, best first (ties: lower slot first), and scores."""
        idx, c = cos if cos is not None else self.cosines(feature)
        if idx.size == 0:
            return idx, c
        score = retrieval_scores(c, self.episodic.phases[idx], phase_index(phase), self.cfg.gamma)
        k = min(self.cfg.retrieve_k, idx.size)
        if idx.size > 4 * k:
            part = np.argpartition(-score, k - 1)[:k]
            order = part[np.lexsort((idx[part], -score[part]))]
        else:
            order = np.lexsort((idx, -score))[:k]
        return idx[order], score[order]

    def context(self, feature: np.ndarray, phase, cos=None) -> np.ndarray:
        """The memory context c_t (layout in the module docstring); zeros when DMIS is disabled."""
        A = self.action_dim
        out = np.zeros(self.context_dim, dtype=np.float32)
        if not self.cfg.enabled:
            return out
        idx, c = cos if cos is not None else self.cosines(feature)
        sel, scores = self.retrieve(feature, phase, (idx, c))
        self.last_retrieved, self.last_scores = sel, scores
        em = self.episodic
        if sel.size:
            picked = np.searchsorted(idx, sel)   # idx is sorted: the cosines of the retrieved slots
            out[0] = em.rewards[sel].mean()
            out[1:4] = np.bincount(em.phases[sel], minlength=3)[:3] / sel.size
            out[4] = c[picked].mean()
            out[5:5 + A] = em.actions[sel].mean(axis=0)
            out[5 + A] = sel.size / self.cfg.retrieve_k
        out[6 + A:] = self.working.read(feature)
        return out

    # ------------------------------------------------------------ write
    def write(self, feature, action, reward: float, s: float, phase) -> bool:
        """After acting: push (f, a, r) to the working memory; offer (f, a, r, s, phi) to the episodic
        memory (stored when s > tau_t, Eq. 7).  Returns whether it was stored."""
        self.last_stored = False
        if not self.cfg.enabled:
            return False
        f = np.asarray(feature, dtype=np.float32).reshape(-1)
        if f.shape[0] != self.feature_dim:
            raise ValueError(f"feature has size {f.shape[0]}, expected {self.feature_dim}")
        a = _action_vector(action, self.action_dim)
        self.working.push(f, a, float(reward))
        self.last_stored = self.episodic.offer(f, a, float(reward), float(s), phase_index(phase),
                                               self.owner, self.episode, self.t)
        self.t += 1
        return self.last_stored

    # ------------------------------------------------------------ checkpoint
    def state_dict(self, include_episodic: bool = True) -> dict:
        out = {"working": self.working.state_dict(), "owner": self.owner, "episode": int(self.episode),
               "t": int(self.t), "feature_dim": self.feature_dim, "action_dim": self.action_dim}
        if include_episodic:
            out["episodic"] = self.episodic.state_dict()
        return out

    def load_state_dict(self, state: dict) -> None:
        if int(state["feature_dim"]) != self.feature_dim or int(state["action_dim"]) != self.action_dim:
            raise ValueError(f"DualMemory state has feature/action dim {state['feature_dim']}/{state['action_dim']}, "
                             f"this memory has {self.feature_dim}/{self.action_dim}")
        self.working.load_state_dict(state["working"])
        if "episodic" in state:
            self.episodic.load_state_dict(state["episodic"])
        self.owner, self.episode, self.t = int(state["owner"]), int(state["episode"]), int(state["t"])
