"""PACC: the phase-adaptive cognitive controller (paper Sec. 3.3, Eqs. 1-3; Appendix A.1, Eqs. 15-18).

One :class:`PhaseController` per env.  Per env step (after the observation o_t arrived)::

    phi = pacc.update(cognitive_reward, memory_similarity)   # Eqs. 15-18
    pacc.one_hot(), pacc.entropy_scale, pacc.theta_base      # eta(phi), Eq. 2
    pacc.changed                                             # I[phi_t != phi_{t-1}] for Eq. 19

``cognitive_reward`` is r^c_t = r_ext + affordance score (docs/design.md "Cognitive reward r^c"); ``memory_similarity`` is
max_e cos(f(o_t), f(e.o)) over the episodic memory (None when it is empty or DMIS is off).
Call ``reset()`` at the start of every episode (the phase returns to explore).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Optional

import numpy as np

from cpp_mujoco.envs.spec import PHASES

__all__ = ["PHASES", "EXPLORE", "APPROACH", "COMPLETE", "PhaseConfig", "PhaseController",
           "phase_index", "window_mean"]

EXPLORE, APPROACH, COMPLETE = 0, 1, 2


def phase_index(phase) -> int:
    """'explore' | 'approach' | 'complete' | 0 | 1 | 2 -> 0 | 1 | 2."""
    if isinstance(phase, str):
        if phase not in PHASES:
            raise ValueError(f"unknown phase {phase!r}; expected one of {PHASES}")
        return PHASES.index(phase)
    p = int(phase)
    if p not in (0, 1, 2):
        raise ValueError(f"phase index must be 0, 1 or 2, got {phase!r}")
    return p


def window_mean(values, window: int, mode: str) -> float:
    """Mean of the last ``window`` values.

    mode "fixed": sum / window, the literal Eqs. 15 and 23 (early in an episode the missing steps count
    as 0); mode "available": sum / number of values present (0 when none).
    """
    if mode == "fixed":
        return float(sum(values)) / window
    if mode == "available":
        return float(sum(values)) / len(values) if len(values) else 0.0
    raise ValueError(f"window mode must be 'fixed' or 'available', got {mode!r}")


@dataclass
class PhaseConfig:
    progress_window: int = 20
    """k of Eq. 15: reward averaging window."""
    tau_explore: float = 0.4
    """Eq. 16 / Table 5: explore -> approach when Progress_t > tau_explore."""
    tau_approach: float = 0.7
    """Eq. 16 / Table 5: approach -> complete when Progress_t > tau_approach."""
    stagnation_window: int = 50
    """m of Eq. 17 (Table 5)."""
    stagnation_epsilon: float = 0.05
    """epsilon of Eq. 17: a step with r^c < epsilon is non-productive."""
    stagnation_fraction: float = 0.8
    """lambda of Eq. 17: stagnation when more than lambda * m of the last m steps are non-productive."""
    w_explore: tuple = (0.8, 0.5, 0.2)
    """Table 5: exploration weight per phase (explore, approach, complete)."""
    entropy_reference: float = 0.5
    """The actor's entropy coefficient is multiplied by w_explore(phi) / entropy_reference."""
    theta_base: tuple = (0.5, 0.6, 0.7)
    """Table 5: base jump threshold per phase, b^jump(phi) of Eq. 2 / theta_base of Eq. 25."""
    use_memory_term: bool = True
    """Include max cos to episodic memory in Progress (Eq. 15).  False for cpp_no_dmis."""
    fixed_phase: Optional[str] = None
    """cpp_no_pacc: hold phi at this phase (e.g. 'approach'): no transitions, no stagnation reset."""
    window_mode: str = "fixed"
    """'fixed' (divide by k, literal Eq. 15) or 'available' (divide by the steps seen this episode)."""


class PhaseController:
    """Stateful PACC for one env."""

    def __init__(self, cfg: PhaseConfig | None = None):
        self.cfg = cfg or PhaseConfig()
        c = self.cfg
        if len(c.w_explore) != 3 or len(c.theta_base) != 3:
            raise ValueError("w_explore and theta_base need one value per phase (3)")
        self._fixed = None if c.fixed_phase is None else phase_index(c.fixed_phase)
        self._rewards: deque = deque(maxlen=c.progress_window)
        self._low: deque = deque(maxlen=c.stagnation_window)
        self.reset()

    # ---------------------------------------------------------------- episode
    def reset(self) -> None:
        """Start of an episode: phase explore (or the fixed phase), empty windows."""
        self.phase = EXPLORE if self._fixed is None else self._fixed
        self.prev_phase = self.phase
        self.changed = False
        self.stagnant = False
        self.progress = 0.0
        self._rewards.clear()
        self._low.clear()

    # ---------------------------------------------------------------- step
    def compute_progress(self, memory_similarity: Optional[float]) -> float:
        """Eq. 15: mean r^c over the last k steps + max_e cos(f(o_t), f(e.o)) (0 if no memory)."""
        c = self.cfg
        prog = window_mean(self._rewards, c.progress_window, c.window_mode)
        if c.use_memory_term and memory_similarity is not None:
            prog += float(memory_similarity)
        return prog

    def is_stagnant(self) -> bool:
        """Eq. 17: sum over the last m steps of I[r < eps] > lambda * m (strict)."""
        c = self.cfg
        return sum(self._low) > c.stagnation_fraction * c.stagnation_window

    def update(self, cognitive_reward: float, memory_similarity: Optional[float] = None) -> int:
        """Feed r^c_t (and the episodic max-cosine); returns phi_t as an index into PHASES."""
        c = self.cfg
        r = float(cognitive_reward)
        self._rewards.append(r)
        self._low.append(1 if r < c.stagnation_epsilon else 0)
        self.progress = self.compute_progress(memory_similarity)
        self.stagnant = self.is_stagnant()
        self.prev_phase = self.phase
        if self._fixed is not None:  # cpp_no_pacc
            self.phase = self._fixed
        else:
            new = self.phase  # Eq. 16: one step up at most, never down
            if self.phase == EXPLORE and self.progress > c.tau_explore:
                new = APPROACH
            elif self.phase == APPROACH and self.progress > c.tau_approach:
                new = COMPLETE
            if self.stagnant:  # Eq. 18 overrides Eq. 16
                new = EXPLORE
            self.phase = new
        self.changed = self.phase != self.prev_phase
        return self.phase

    # ---------------------------------------------------------------- eta(phi), Eq. 2
    @property
    def phase_name(self) -> str:
        return PHASES[self.phase]

    def one_hot(self) -> np.ndarray:
        v = np.zeros(3, dtype=np.float32)
        v[self.phase] = 1.0
        return v

    @property
    def w_explore(self) -> float:
        return float(self.cfg.w_explore[self.phase])

    @property
    def entropy_scale(self) -> float:
        """Multiplier for the actor's entropy coefficient: w_explore(phi) / 0.5."""
        return self.w_explore / self.cfg.entropy_reference

    @property
    def theta_base(self) -> float:
        return float(self.cfg.theta_base[self.phase])

    # ---------------------------------------------------------------- checkpoint
    def state_dict(self) -> dict:
        return {
            "phase": int(self.phase), "prev_phase": int(self.prev_phase), "changed": bool(self.changed),
            "stagnant": bool(self.stagnant), "progress": float(self.progress),
            "rewards": np.asarray(self._rewards, dtype=np.float64),
            "low": np.asarray(self._low, dtype=np.int8),
            "progress_window": int(self.cfg.progress_window),
            "stagnation_window": int(self.cfg.stagnation_window),
        }

    def load_state_dict(self, state: dict) -> None:
        c = self.cfg
        for key, want in (("progress_window", c.progress_window), ("stagnation_window", c.stagnation_window)):
            if int(state[key]) != want:
                raise ValueError(f"PhaseController state has {key}={state[key]}, config has {want}")
        rewards = np.asarray(state["rewards"], dtype=np.float64).reshape(-1)
        low = np.asarray(state["low"]).reshape(-1)
        if rewards.shape[0] > c.progress_window or low.shape[0] > c.stagnation_window:
            raise ValueError(f"PhaseController state windows have lengths {rewards.shape[0]}/{low.shape[0]}, "
                             f"more than the config's {c.progress_window}/{c.stagnation_window}")
        self.phase = phase_index(state["phase"])
        self.prev_phase = phase_index(state["prev_phase"])
        self.changed = bool(state["changed"])
        self.stagnant = bool(state["stagnant"])
        self.progress = float(state["progress"])
        self._rewards.clear()
        self._rewards.extend(float(x) for x in rewards)
        self._low.clear()
        self._low.extend(int(x) for x in low)
