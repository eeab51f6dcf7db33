"""All three cognition modules for a batch of envs, with the per-step call sequence of the agent.

:class:`CognitionBatch` is a thin wrapper: one shared :class:`FeatureNormalizer`, and per env one
:class:`PhaseController`, one :class:`DualMemory` and one :class:`Regulator` (the per-env objects are
the unit-tested pieces; with ``num_envs=1`` this is exactly the paper's single-agent setting).  By default
the envs' DualMemory objects share one EpisodicMemory, the run's memory (``shared_episodic``).

Per env step, for all N envs at once::

    out = cog.observe(embedding, reward, affordance_score, reward_pred, obs_error, affordance_map)
    # out.phase_onehot (N, 3) and out.context (N, C) go to actor / critic and into replay (Eq. 14);
    # out.entropy_scale scales the actor entropy coefficient; out.jump is Eq. 12's j_t.
    actions = policy(...)
    cog.commit(actions)           # writes working / episodic memory (Eq. 7)

    cog.reset(env_ids)            # when those envs start a new episode (after commit)

``observe`` inputs, all with a leading env axis N: ``embedding`` (N, D) encoder embedding (detached);
``reward`` (N,) extrinsic reward r_t that arrived with o_t; ``affordance_score`` (N,) s_t
(docs/design.md "Affordance score and intrinsic reward");
``reward_pred`` (N,) the world model prior's r_hat_t for this step; ``obs_error`` (N,) epsilon_o
(:func:`observation_rmse` of o_t and the prior's o_hat_t); ``affordance_map`` (N, H, W) in [0, 1] or None.
A terminal observation may be observed and committed with ``actions=None`` (zero action vector) so the
success step can enter the episodic memory.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Literal, Optional, Sequence

import numpy as np

from .features import FeatureConfig, FeatureNormalizer
from .memory import DualMemory, EpisodicMemory, MemoryConfig, context_dim, surprise
from .phase import PhaseConfig, PhaseController
from .regulator import Regulator, RegulatorConfig
from .reward import check_score_range, cognitive_reward

__all__ = ["CognitionConfig", "CognitionBatch", "CognitionOutput"]


@dataclass
class CognitionConfig:
    """The `cpp` section: the three modules' settings (Table 5 and docs/design.md "CPP layer").
    The ablations are recipes that switch one module off (cpp_mujoco/agents/recipes/cpp/)."""

    features: FeatureConfig = field(default_factory=FeatureConfig)
    """f(o), the normalised encoder embedding."""
    phase: PhaseConfig = field(default_factory=PhaseConfig)
    """PACC (Eqs. 1-3, 15-18)."""
    memory: MemoryConfig = field(default_factory=MemoryConfig)
    """DMIS (Eqs. 4-7, 19-22) and the context c."""
    regulator: RegulatorConfig = field(default_factory=RegulatorConfig)
    """UMPR (Eqs. 8-10, 23-28) and Eq. 12's jump flag."""
    shared_episodic: bool = True
    """CognitionBatch: one episodic memory (and one tau_t) for the run, written by all envs (True), or one
    per env (False).  With one env the two are the same."""
    score_range: Optional[tuple] = None
    """(floor, target) of the affordance score in r^c (:func:`cognitive_reward`); None: the raw score."""
    pacc: Literal["paper", "calibrated"] = "calibrated"
    """How the run's config derives PACC's inputs: "calibrated" (score_range from the affordance net's
    measured range on the run's task and Eq. 15's reward-weighted memory term), or "paper" (Table 5 on
    the raw score, on which Progress cannot leave explore without DMIS's memory term; docs/decisions.md
    "PACC calibration"). The stack itself reads only score_range and memory, so a bare
    ``CognitionConfig()`` has the raw score; ``training.config.resolve(...).cpp`` is a run's config."""

    def __post_init__(self):
        self.score_range = check_score_range(self.score_range)


@dataclass
class CognitionOutput:
    phase: np.ndarray          # (N,) int64, index into PHASES
    phase_onehot: np.ndarray   # (N, 3) float32
    context: np.ndarray        # (N, context_dim) float32
    entropy_scale: np.ndarray  # (N,) w_explore(phi) / 0.5
    theta: np.ndarray          # (N,) jump threshold theta_t
    jump: np.ndarray           # (N,) bool, Eq. 12
    progress: np.ndarray       # (N,) Eq. 15
    stagnant: np.ndarray       # (N,) bool, Eq. 17
    surprise: np.ndarray       # (N,) Eq. 19
    uncertainty: np.ndarray    # (N,) U_t, Eq. 24
    tau: np.ndarray            # (N,) surprise threshold tau_{t-1} (tau_t is set at commit)
    memory_size: np.ndarray    # (N,) episodic memory entries


class CognitionBatch:
    def __init__(self, cfg: CognitionConfig | None, num_envs: int, feature_dim: int, action_dim: int = 12):
        self.cfg = cfg or CognitionConfig()
        self.num_envs, self.feature_dim, self.action_dim = int(num_envs), int(feature_dim), int(action_dim)
        self.features = FeatureNormalizer(feature_dim, self.cfg.features)
        shared = EpisodicMemory(self.cfg.memory, feature_dim, action_dim) if self.cfg.shared_episodic else None
        self.phase = [PhaseController(self.cfg.phase) for _ in range(self.num_envs)]
        self.memory = [DualMemory(self.cfg.memory, feature_dim, action_dim, episodic=shared, owner=i)
                       for i in range(self.num_envs)]
        self.regulator = [Regulator(self.cfg.regulator) for _ in range(self.num_envs)]
        self._pending: list = [None] * self.num_envs

    def for_evaluation(self, num_envs: int) -> "CognitionBatch":
        """A batch for `num_envs` evaluation envs that starts from copies of this batch's feature
        statistics and episodic memory (the run's memory; eval env i copies env i mod N's when not
        shared) with fresh phases, working memories and regulators. It never writes back here.

        The memory copies are forks (EpisodicMemory.fork): equal to deep copies in every value they
        give, they read one frozen snapshot of the run's f(o) rows instead of copying them per
        evaluation episode, and the forks of one snapshot can compute their cosines together
        (:meth:`prefetch`)."""
        ev = CognitionBatch(self.cfg, num_envs, self.feature_dim, self.action_dim)
        ev.features = copy.deepcopy(self.features)
        shared = self.memory[0].episodic.fork() if self.cfg.shared_episodic else None
        for i, mem in enumerate(ev.memory):
            mem.episodic = shared if shared is not None else self.memory[i % self.num_envs].episodic.fork()
            mem.owner = self.num_envs + i  # writer ids of their own: the recency exclusion never hides run memories
        return ev

    def prefetch(self, embedding) -> None:
        """Announce the embeddings the next :meth:`observe` gets, (N, D) as there: their features'
        cosines with the episodic memory are then computed in one pass over its rows with the other
        queries announced on the same rows (other envs of this batch, other evaluation batches forked
        from the same run memory), the same values as without it. Optional; changes no state."""
        if not self.cfg.memory.enabled:
            return
        emb = np.asarray(embedding, dtype=np.float32).reshape(self.num_envs, self.feature_dim)
        self._queue(self.features(emb, update=False))   # what observe's call computes before it updates the mean

    def _queue(self, feats: np.ndarray) -> None:
        for mem, f in zip(self.memory, feats):
            if mem.episodic.size:
                mem.episodic.rows.queue(f)

    @property
    def context_dim(self) -> int:
        return context_dim(self.action_dim)

    def reset(self, env_ids: Optional[Sequence[int]] = None) -> None:
        """New episode for these envs (all by default).  An uncommitted step of theirs is dropped."""
        for i in range(self.num_envs) if env_ids is None else env_ids:
            self.phase[i].reset()
            self.memory[i].reset()
            self.regulator[i].reset()
            self._pending[i] = None

    def observe(self, embedding, reward, affordance_score, reward_pred, obs_error,
                affordance_map=None) -> CognitionOutput:
        N = self.num_envs
        if any(p is not None for p in self._pending):
            raise RuntimeError("CognitionBatch.observe: commit() the previous step's actions first")
        emb = np.asarray(embedding, dtype=np.float32).reshape(N, self.feature_dim)
        r = np.asarray(reward, dtype=np.float64).reshape(N)
        score = np.asarray(affordance_score).reshape(N)
        rc = cognitive_reward(r, score, self.cfg.score_range)
        reg_range = self.cfg.regulator.score_range   # UMPR's own scale (docs/cpp.md item 16)
        rc_reg = rc if reg_range is None else cognitive_reward(r, score, reg_range)
        r_hat = np.asarray(reward_pred, dtype=np.float64).reshape(N)
        r_err = np.abs(r - r_hat)
        eps_o = np.asarray(obs_error, dtype=np.float64).reshape(N)
        feats = self.features(emb)
        if self.cfg.memory.enabled and self.num_envs > 1:   # the envs' cosines in one pass over each memory
            self._queue(feats)
        out = CognitionOutput(
            phase=np.zeros(N, np.int64), phase_onehot=np.zeros((N, 3), np.float32),
            context=np.zeros((N, self.context_dim), np.float32), entropy_scale=np.zeros(N, np.float32),
            theta=np.zeros(N), jump=np.zeros(N, bool), progress=np.zeros(N), stagnant=np.zeros(N, bool),
            surprise=np.zeros(N), uncertainty=np.zeros(N), tau=np.zeros(N), memory_size=np.zeros(N, np.int64))
        for i in range(N):
            pc, mem, reg, f = self.phase[i], self.memory[i], self.regulator[i], feats[i]
            cos = mem.cosines(f)
            phi = pc.update(rc[i], mem.max_similarity(cos))               # Eqs. 15-18
            s = surprise(r[i], r_hat[i], eps_o[i], pc.changed)      # Eq. 19
            out.context[i] = mem.context(f, phi, cos)                      # Eqs. 6, 21-22
            out.theta[i] = reg.update(rc_reg[i], eps_o[i], r_err[i], pc.theta_base)  # Eqs. 23-28
            if affordance_map is not None:
                out.jump[i] = reg.jump(np.asarray(affordance_map[i]))      # Eq. 12
            out.phase[i], out.phase_onehot[i] = phi, pc.one_hot()
            out.entropy_scale[i], out.progress[i], out.stagnant[i] = pc.entropy_scale, pc.progress, pc.stagnant
            out.surprise[i], out.uncertainty[i] = s, reg.uncertainty
            out.tau[i], out.memory_size[i] = mem.episodic.tau, mem.episodic.size
            self._pending[i] = (f, float(rc[i]), s, phi)
        return out

    def commit(self, actions=None) -> np.ndarray:
        """Write the observed step with the chosen actions ((N,) ints, (N, A) vectors, or None for zero
        action vectors); returns (N,) bool, whether each step entered the episodic memory."""
        stored = np.zeros(self.num_envs, bool)
        for i in range(self.num_envs):
            if self._pending[i] is None:
                raise RuntimeError(f"CognitionBatch.commit: env {i} has no observed step to commit")
            f, rc, s, phi = self._pending[i]
            a = None if actions is None else actions[i]
            stored[i] = self.memory[i].write(f, a, rc, s, phi)  # Eq. 7: stores (f, a, r^c, s, phi)
            self._pending[i] = None
        return stored

    # ---------------------------------------------------------------- checkpoint
    def state_dict(self) -> dict:
        shared = self.cfg.shared_episodic
        envs = [{"phase": self.phase[i].state_dict(),
                 "memory": self.memory[i].state_dict(include_episodic=not shared),
                 "regulator": self.regulator[i].state_dict()} for i in range(self.num_envs)]
        pending = [None if p is None else {"feature": p[0].copy(), "reward": p[1], "surprise": p[2], "phase": int(p[3])}
                   for p in self._pending]
        out = {"num_envs": self.num_envs, "feature_dim": self.feature_dim, "action_dim": self.action_dim,
               "shared_episodic": shared, "features": self.features.state_dict(), "envs": envs,
               "pending": pending}
        if shared:
            out["episodic"] = self.memory[0].episodic.state_dict()
        return out

    def load_state_dict(self, state: dict) -> None:
        mine = {"num_envs": self.num_envs, "feature_dim": self.feature_dim, "action_dim": self.action_dim,
                "shared_episodic": self.cfg.shared_episodic}
        for key, want in mine.items():
            if state[key] != want:
                raise ValueError(f"CognitionBatch state has {key}={state[key]!r}, this batch has {want!r}")
        self.features.load_state_dict(state["features"])
        if self.cfg.shared_episodic:
            self.memory[0].episodic.load_state_dict(state["episodic"])
        for i, env in enumerate(state["envs"]):
            self.phase[i].load_state_dict(env["phase"])
            self.memory[i].load_state_dict(env["memory"])
            self.regulator[i].load_state_dict(env["regulator"])
        self._pending = [None if p is None else
                         (np.asarray(p["feature"], np.float32).copy(), float(p["reward"]), float(p["surprise"]), int(p["phase"]))
                         for p in state["pending"]]
