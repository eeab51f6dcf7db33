"""Jump-label bookkeeping for LS-Imagine's long-term branch (docs/design.md "Jump labels"), one object per env.

Pure numpy bookkeeping: the caller computes maps and scores (``cpp_mujoco.affordance``), this
object decides when to zoom, flags jumps, and resolves each jump's (Delta, G) as later steps arrive.

Per env step, in the collection loop::

    p = concentration(M)                       # cpp_mujoco.affordance.score
    if labeler.wants_zoom(p, decision):          # decision: None (LS-Imagine's rule) or CPP's j_t
        o_z, win = zoom_observation(rgb, M); M_z = predictor.predict_zoomed(...); s_z = affordance_score(M_z)
    res = labeler.push(score=s, concentration=p, reward=r, intrinsic=r_int,
                       zoom_score=s_z or None, centred=peak_near_centre(M), decision=decision)
    res.index, res.jump          -> store with the step (jump head label)
    res.resolved                 -> [(index, delta, G, capped)] to write back into replay
                                    (capped: expired unreached, mask it)
    ...
    at episode end:  labeler.mark_episode_end()   (optional: then keep stepping to resolve; those
                                                   pushes return past_end=True, mask those steps)
                     leftover = labeler.flush_episode_end()   -> [index, ...] still pending: mask them

Definitions (index i counts this env's pushes, across episodes, from 0):

- Zoom decision: ``p_i > mean(p) + std(p)`` over this env's *earlier* pushes (lifetime running
  stats, population std; never before the first push). ``p_i`` is then added to the stats.
  CPP replaces this rule by its own decision (the ``decision`` argument, Eq. 12's j_t).
- ``is_zoomed_i``: ``s'_i >= s_i + zoomed_std * spread`` (LS-Imagine's gate, ``zoomed_std = 2``;
  ``None``: no gate, every zoom). ``spread`` (``gate_spread``) is ``"score"``, std(s) over the
  earlier pushes' scores (LS-Imagine's), or ``"step"``, the std of the earlier one-step score
  changes ``s_k - s_{k-1}`` within an episode (CPP's, docs/decisions.md "CPP's jump labels on
  every task"); then ``s_i`` is added. ``jump_i = is_zoomed_i and centred``
  (the peak near the centre); with a CPP decision, ``jump_i = decision and is_zoomed_i`` (Eq. 12
  already asks for a centred peak). The gate keeps a zoom that shows barely more of the target
  than the frame itself from becoming a jump that "arrives" on the next step (Δ = 1), which
  happens when the next step's score change beats the zoom's gain s'_i - s_i: ``"step"``
  measures the gain on that scale.
- ``Delta_i`` for a zoomed step (``is_zoomed_i``, centred or not: LS-Imagine trains the jump
  transition and its Delta and G heads on every zoomed step, and the jump head on ``jump_i``):
  the smallest ``k >= 1`` with ``s_{i+k} > s'_i`` (strictly); when
  ``k`` reaches ``max_steps`` without that, the label *expires* (``capped=True``): the target
  was never reached, so the caller masks its Delta and G as for a label still pending when its
  episode ends. Training Δ = max_steps there would teach the model jumps that arrive somewhere
  they never did.
- ``G_i``: the discount-weighted mean of ``u = reward + intrinsic`` over the steps strictly inside
  the jump, ``sum_{k=1}^{Delta-1} gamma^(k-1) u_{i+k} / sum_{k=1}^{Delta-1} gamma^(k-1)``, and 0 when
  ``Delta = 1``. ``reward`` is the reward received on arriving at the pushed observation (the
  Dreamer convention), so ``u_{i+Delta}`` is the reward after the jump: the lambda return of 4.2
  adds it as ``gamma^(Delta-1) r_{t+1}`` and turns ``G`` back into a sum with
  ``sum_{k<Delta-1} gamma^k``.
- A label still pending when the episode ends is unresolved: :meth:`flush_episode_end` returns
  its index and the caller masks Delta and G there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple


def discounted_mean(u, gamma: float) -> float:
    """``sum_k gamma^k u_k / sum_k gamma^k`` over ``u`` in order (0 for none): G of a jump whose
    inside steps' ``reward + intrinsic`` are ``u`` (module docstring)."""
    num = den = 0.0
    w = 1.0
    for x in u:
        num += w * float(x)
        den += w
        w *= gamma
    return num / den if den else 0.0


class Resolved(NamedTuple):
    index: int
    delta: int
    G: float
    capped: bool


@dataclass
class PushResult:
    index: int            # this step's index (per-env counter, across episodes)
    zoom: bool            # a zoom was taken (concentration above mean + std)
    is_zoomed: bool       # the zoomed score beat the score by 2 std
    jump: bool            # jump label of this step (is_zoomed and centred); False past the end
    past_end: bool        # pushed after mark_episode_end(): only resolves, mask this step
    resolved: list[Resolved] = field(default_factory=list)


GATE_SPREADS = ("score", "step")


class RunningStats:
    """Running mean and population std (Welford), lifetime."""

    def __init__(self):
        self.n = 0
        self.mean = 0.0
        self.m2 = 0.0

    def add(self, x: float) -> None:
        self.n += 1
        d = x - self.mean
        self.mean += d / self.n
        self.m2 += d * (x - self.mean)

    @property
    def std(self) -> float:
        return math.sqrt(self.m2 / self.n) if self.n else 0.0

    def state_dict(self) -> dict:
        return {"n": self.n, "mean": self.mean, "m2": self.m2}

    def load_state_dict(self, d: dict) -> None:
        self.n, self.mean, self.m2 = int(d["n"]), float(d["mean"]), float(d["m2"])


class JumpLabeler:
    """Per-env jump labels (module docstring). ``gamma`` 0.997 as the agent's discount;
    ``gate_spread`` the spread the zoomed-score gate measures the zoom gain in (``"score"``,
    LS-Imagine's std(s), or ``"step"``, the std of one-step score changes: CPP's
    `RegulatorConfig.jump_gate_spread`)."""

    def __init__(self, gamma: float = 0.997, max_steps: int = 64, zoomed_std: float | None = 2.0,
                 gate_spread: str = "score"):
        if max_steps < 1:
            raise ValueError("max_steps must be >= 1")
        if gate_spread not in GATE_SPREADS:
            raise ValueError(f"unknown gate spread {gate_spread!r}; valid: {', '.join(GATE_SPREADS)}")
        self.gamma = gamma
        self.max_steps = max_steps
        self.zoomed_std = zoomed_std
        self.gate_spread = gate_spread
        self.p_stats = RunningStats()
        self.s_stats = RunningStats()
        self.ds_stats = RunningStats()                 # one-step score changes within an episode
        self._last_score: float | None = None          # the previous push's score in this episode
        self.index = 0
        self.past_end = False
        self._pending: list[tuple[int, float]] = []   # (index, zoomed score) in index order
        self._u: dict[int, float] = {}                 # index -> reward + intrinsic, while needed

    # ---- queries --------------------------------------------------------------------------------
    def wants_zoom(self, concentration: float, decision: bool | None = None) -> bool:
        """Whether this step zooms (doesn't change state): ``decision`` when given (CPP's Eq. 12
        j_t = [max M_t > θ_t], centred), else whether its map is concentrated enough."""
        if self.past_end:
            return False
        if decision is not None:
            return bool(decision)
        if self.p_stats.n == 0:
            return False
        return concentration > self.p_stats.mean + self.p_stats.std

    @property
    def pending(self) -> list[int]:
        return [i for i, _ in self._pending]

    # ---- updates --------------------------------------------------------------------------------
    def push(self, score: float, concentration: float, reward: float = 0.0, intrinsic: float = 0.0,
             zoom_score: float | None = None, centred: bool = False, decision: bool | None = None) -> PushResult:
        """Record one step; see the module docstring. ``zoom_score`` (s'_t) is required exactly
        when :meth:`wants_zoom` is true for ``concentration`` and ``decision``, and ignored past the
        end. A ``decision`` replaces the mean + std zoom rule and the centre test; the zoomed-score
        gate still applies."""
        i = self.index
        zoom = self.wants_zoom(concentration, decision)
        if zoom and zoom_score is None:
            raise ValueError("wants_zoom() is true for this step: pass zoom_score (s' of the zoomed map)")
        self._u[i] = float(reward) + float(intrinsic)
        resolved = self._resolve(i, float(score))
        spread = self.s_stats.std if self.gate_spread == "score" else self.ds_stats.std
        is_zoomed = bool(zoom and (self.zoomed_std is None or zoom_score >= score + self.zoomed_std * spread))
        jump = bool(is_zoomed and (centred if decision is None else True))
        if is_zoomed:   # LS-Imagine resolves Δ and G for every zoomed step, centred or not
            self._pending.append((i, float(zoom_score)))
        if not self.past_end:
            self.p_stats.add(float(concentration))
            self.s_stats.add(float(score))
            if self._last_score is not None:
                self.ds_stats.add(float(score) - self._last_score)
            self._last_score = float(score)
        self._trim()
        self.index += 1
        return PushResult(i, zoom, is_zoomed, jump, self.past_end, resolved)

    def _resolve(self, i: int, score: float) -> list[Resolved]:
        out, keep = [], []
        for j, target in self._pending:
            k = i - j
            if score > target:
                out.append(Resolved(j, k, self._mean_u(j, k), False))
            elif k >= self.max_steps:
                out.append(Resolved(j, self.max_steps, self._mean_u(j, self.max_steps), True))
            else:
                keep.append((j, target))
        self._pending = keep
        return out

    def _mean_u(self, j: int, delta: int) -> float:
        return discounted_mean([self._u[j + k] for k in range(1, delta)], self.gamma)

    def _trim(self) -> None:
        first = self._pending[0][0] if self._pending else self.index + 1
        for k in [k for k in self._u if k <= first]:
            del self._u[k]

    def mark_episode_end(self) -> None:
        """The episode ended: later pushes (if the driver steps on to resolve pending labels)
        only resolve, create no jumps, don't update the statistics and come back ``past_end``."""
        self.past_end = True

    def flush_episode_end(self) -> list[int]:
        """End the episode: return the indices still pending (their Delta and G stay masked) and
        clear the episode state. The running statistics and the index counter carry on."""
        left = self.pending
        self._pending = []
        self._u.clear()
        self.past_end = False
        self._last_score = None
        return left

    def state_dict(self) -> dict:
        return {"p": self.p_stats.state_dict(), "s": self.s_stats.state_dict(), "ds": self.ds_stats.state_dict(),
                "last_score": self._last_score, "index": self.index}

    def load_state_dict(self, d: dict) -> None:
        self.p_stats.load_state_dict(d["p"])
        self.s_stats.load_state_dict(d["s"])
        # checkpoints from before the "step" spread existed: its statistics start empty
        self.ds_stats.load_state_dict(d.get("ds", RunningStats().state_dict()))
        self._last_score = None if d.get("last_score") is None else float(d["last_score"])
        self.index = int(d["index"])
