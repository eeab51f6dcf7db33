"""One call per vector-env step that runs the whole affordance side of LS-Imagine
(docs/design.md "LS-Imagine layer").

:class:`AffordancePipeline` wires :class:`~cpp_mujoco.affordance.predictor.AffordancePredictor`,
:mod:`~cpp_mujoco.affordance.score` and one
:class:`~cpp_mujoco.ls_imagine.jump_labels.JumpLabeler` per env. The agent integration can use it
as is or call the pieces itself.

    pipe = AffordancePipeline(AffordancePredictor.load(), task="HarvestLog-v0", num_envs=N)
    out = pipe.reset_envs(obs_rgb)                 # at reset: maps for the first frames, no reward
    out = pipe.step(obs_rgb, rewards, envs=None)   # after every env.step (rewards of that step)
    out = pipe.step(obs_rgb, rewards, maps=M, decisions=j)   # CPP: maps it computed, Eq. 12's j_t
    out.maps (N,H,W)  out.score (N,)  out.intrinsic (N,)  out.concentration (N,)
    out.zoom (N,) bool  out.zoomed_rgb / out.zoomed_maps (N,H,W[,3], zeros where no zoom)
    out.is_zoomed (N,) bool (the zoom passed the gate)  out.zoom_intrinsic (N,) (0 where not is_zoomed)
    out.jump (N,) bool  out.index (N,)  out.resolved[i] -> [Resolved(index, delta, G, capped)]
    leftover = pipe.end_episode(i)                 # before env i's next reset: unresolved indices

``envs`` is needed only by an oracle-mode predictor. Indices are per env (JumpLabeler.index).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cpp_mujoco.affordance.score import (
    INTRINSIC_SCALE,
    SIGMA_FRAC,
    IntrinsicReward,
    affordance_score,
    concentration,
    peak_near_centre,
    zoom_observation,
)
from cpp_mujoco.ls_imagine.jump_labels import JumpLabeler, Resolved


@dataclass
class PipelineStep:
    maps: np.ndarray
    score: np.ndarray
    intrinsic: np.ndarray
    concentration: np.ndarray
    zoom: np.ndarray
    zoomed_rgb: np.ndarray
    zoomed_maps: np.ndarray
    zoom_score: np.ndarray
    is_zoomed: np.ndarray
    zoom_intrinsic: np.ndarray
    jump: np.ndarray
    index: np.ndarray
    past_end: np.ndarray
    resolved: list[list[Resolved]] = field(default_factory=list)


class AffordancePipeline:
    def __init__(self, predictor, task, num_envs: int = 1, gamma: float = 0.997, max_steps: int = 64,
                 centre_frac: float = 0.5, zoom_kwargs: dict | None = None,
                 intrinsic_scale: float = INTRINSIC_SCALE, intrinsic_reward: str = "gated",
                 intrinsic_sigma: float = SIGMA_FRAC, zoomed_std: float | None = 2.0, gate_spread: str = "score"):
        self.predictor = predictor
        self.task = task
        self.num_envs = num_envs
        self.centre_frac = centre_frac
        self.zoom_kwargs = dict(zoom_kwargs or {})   # passed to score.zoom_window (rel, fill, ...)
        self.intrinsic = IntrinsicReward(num_envs, scale=intrinsic_scale, kind=intrinsic_reward, gamma=gamma)
        # The intrinsic reward's own centre weighting; the score that zoom, jumps and PACC read keeps
        # the default sigma 0.5 (docs/decisions.md "`intrinsic_sigma`").
        self.intrinsic_sigma = intrinsic_sigma
        self.gate_spread = gate_spread
        self.labelers = [JumpLabeler(gamma=gamma, max_steps=max_steps, zoomed_std=zoomed_std, gate_spread=gate_spread)
                         for _ in range(num_envs)]

    def reset_envs(self, rgb: np.ndarray, which=None, envs=None) -> PipelineStep:
        """Call with the reset frames; resets the intrinsic-reward best of ``which`` (default all)."""
        self.intrinsic.reset(which)
        return self.step(rgb, np.zeros(self.num_envs), envs=envs)

    def end_episode(self, i: int) -> list[int]:
        """Env ``i``'s episode ended: returns the indices of its still-pending jump labels (mask
        them) and resets its intrinsic-reward best; the next frame pushed for ``i`` starts a new
        episode (the vector-env autoreset frame)."""
        self.intrinsic.reset(i)
        return self.labelers[i].flush_episode_end()

    def intrinsic_score(self, maps: np.ndarray, score: np.ndarray | None = None) -> np.ndarray:
        """The score ``(N,)`` the intrinsic reward is computed from: ``score`` (at the default sigma, if
        given) when ``intrinsic_sigma`` is that sigma (``SIGMA_FRAC``), else the maps' score at ``intrinsic_sigma``."""
        if score is not None and self.intrinsic_sigma == SIGMA_FRAC:
            return score
        return np.asarray(affordance_score(maps, self.intrinsic_sigma)).reshape(len(maps))

    def step(self, rgb: np.ndarray, rewards, envs=None, maps: np.ndarray | None = None,
             decisions: np.ndarray | None = None) -> PipelineStep:
        """One step for the N envs. `maps` (N, H, W): this frame batch's maps when the caller already
        predicted them (the U-Net then does not run again); `decisions` (N,) bool: an outside jump
        decision per env (CPP's Eq. 12), replacing the zoom rule and centre test (`JumpLabeler.push`)."""
        rgb = np.asarray(rgb)
        n = self.num_envs
        rewards = np.asarray(rewards, dtype=np.float64).reshape(n)
        if maps is None:
            maps = self.predictor.predict(rgb, self.task, envs=envs) if envs is not None else \
                self.predictor.predict(rgb, self.task)
        elif np.shape(maps) != rgb.shape[:3]:
            raise ValueError(f"maps must be (N, H, W) = {rgb.shape[:3]} for these frames, got {np.shape(maps)}")
        decided = [None] * n if decisions is None else [bool(d) for d in np.asarray(decisions).reshape(n)]
        score = np.asarray(affordance_score(maps)).reshape(n)
        conc = np.asarray(concentration(maps)).reshape(n)
        previous_best = self.intrinsic.best.copy()
        reward_score = self.intrinsic_score(maps, score)
        intrinsic = np.asarray(self.intrinsic.step(reward_score)).reshape(n)
        zoom = np.array([lab.wants_zoom(p, d) for lab, p, d in zip(self.labelers, conc, decided)])
        zoomed_rgb = np.zeros_like(rgb)
        zoomed_maps = np.zeros_like(maps)
        zoom_score = np.zeros(n)
        if zoom.any():
            idx = np.flatnonzero(zoom)
            wins = []
            for i in idx:
                zoomed_rgb[i], w = zoom_observation(rgb[i], maps[i], **self.zoom_kwargs)
                wins.append(w)
            zoomed_maps[idx] = self.predictor.predict_zoomed(zoomed_rgb[idx], self.task,
                                                             current_maps=maps[idx], windows=wins)
            zoom_score[idx] = affordance_score(zoomed_maps[idx])
        out = PipelineStep(maps, score, intrinsic, conc, zoom, zoomed_rgb, zoomed_maps, zoom_score,
                           np.zeros(n, bool), np.zeros(n), np.zeros(n, bool), np.zeros(n, np.int64),
                           np.zeros(n, bool), [])
        for i, lab in enumerate(self.labelers):
            res = lab.push(score=score[i], concentration=conc[i], reward=rewards[i],
                           intrinsic=intrinsic[i], zoom_score=zoom_score[i] if zoom[i] else None,
                           centred=peak_near_centre(maps[i], self.centre_frac), decision=decided[i])
            out.is_zoomed[i], out.jump[i], out.index[i], out.past_end[i] = res.is_zoomed, res.jump, res.index, res.past_end
            out.resolved.append(res.resolved)
        # The zoomed frame's own intrinsic reward (LS-Imagine's intrinsic_on_zoomed), at the
        # intrinsic reward's sigma, on the zooms that passed the gate.
        zoom_reward_score = np.zeros(n)
        if out.is_zoomed.any():
            idx = np.flatnonzero(out.is_zoomed)
            zoom_reward_score[idx] = self.intrinsic_score(zoomed_maps[idx], zoom_score[idx])
        out.zoom_intrinsic = self.intrinsic.zoomed(previous_best, reward_score, zoom_reward_score, out.is_zoomed)
        return out
