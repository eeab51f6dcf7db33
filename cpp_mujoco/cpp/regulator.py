"""UMPR: the uncertainty-modulated prediction regulator (paper Sec. 3.5, Eqs. 8-10; Appendix A.3,
Eqs. 23-28) and the CPP jump flag (Sec. 3.6, Eq. 12).

One :class:`Regulator` per env.  Per env step::

    theta = reg.update(cognitive_reward, obs_error, reward_error, theta_base)  # Eqs. 23-28
    j = reg.jump(affordance_map)                                               # Eq. 12

``cognitive_reward`` is the regulator's r^c_t (docs/cpp.md: the affordance score rescaled to
[0, 1] by the net's range, so Eqs. 26-28's 0.05 / 0.2 thresholds see a signal),
``obs_error`` epsilon_o (RMSE on [0, 1] pixels), ``reward_error`` |r_t - r_hat_t|,
``theta_base`` the PACC base threshold theta_base(phi_t).

    theta_t = theta_base(phi_t) + T_t - S_t - lambda_U * clip((U_t - U_bar) / sd(U), -1, 1)

The last term is Eq. 12's dependence of theta on U_t, which Eq. 25 leaves out: U_t standardised by
its running mean and standard deviation, because its raw spread on our world models is a few
percent of its mean (docs/decisions.md "UMPR scaled to our signals").
Call ``reset()`` at the start of every episode (reward window and stagnation counter; the running
statistics of U are kept for the run).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Literal, Optional

import numpy as np

from .phase import window_mean
from .reward import check_score_range

__all__ = ["RegulatorConfig", "Regulator", "jump_flag", "peak_near_center"]


UNCERTAINTY_NORMS = ("zscore", "ratio")


@dataclass
class RegulatorConfig:
    w_obs: float = 0.5
    """omega_o of Eq. 24 (Table 5)."""
    w_reward: float = 0.3
    """omega_r of Eq. 24 (Table 5)."""
    w_trend: float = 0.2
    """omega_trend of Eq. 24 (Table 5)."""
    reward_window: int = 20
    """N_r of Eq. 23, also the 20-step window of r_bar in Eq. 26."""
    r_threshold: float = 0.05
    """r_threshold of Eq. 23."""
    trend_low: float = 0.05
    """Eq. 26: T_t = -trend_adjust when r_bar < trend_low."""
    trend_high: float = 0.2
    """Eq. 26: T_t = +trend_adjust when r_bar > trend_high."""
    trend_adjust: float = 0.1
    """Eq. 26: the size of the trend adjustment T_t (0 while trend_low <= r_bar <= trend_high)."""
    stagnation_rate: float = 0.01
    """Eq. 27: S_t = min(stagnation_max, stagnation_rate * c_t)."""
    stagnation_max: float = 0.15
    """Eq. 27: the cap of the stagnation penalty S_t."""
    stagnation_reward: float = 0.05
    """Eq. 28: c_t resets to 0 when r_t > stagnation_reward."""
    lambda_u: float = 0.1
    """Weight of the uncertainty term -lambda_U clip((U - U_bar) / sd(U), -1, 1); 0 = the literal
    Eq. 25. 0.1 gives U the same reach as Eq. 26's trend adjustment."""
    u_bar_decay: float = 0.999
    """U_bar and sd(U): exact mean and variance of the first 1/(1-decay) values of U, then EMAs with
    this decay."""
    uncertainty_norm: str = "zscore"
    """How U_t enters theta: "zscore", (U - U_bar) / sd(U); or "ratio", U / U_bar - 1, the first
    reading (its spread on our world models is a few percent, so theta barely moves)."""
    score_range: Optional[tuple] = None
    """(floor, target): the regulator's r^c uses the affordance score rescaled to [0, 1] by this
    range (`reward.cognitive_reward`); None: the r^c the caller passes (PACC's)."""
    modulate: bool = True
    """False for cpp_no_umpr: theta_t = theta_base(phi_t)."""
    center_tolerance: float = 0.25
    """Eq. 12 'peak near the centre': |peak - centre| <= tolerance * size, on each axis."""
    jump_gate_spread: Literal["step", "score"] = "step"
    """The spread in which the zoomed-score gate s'_t >= s_t + zoomed_std * spread measures a zoom
    that Eq. 12 decided (`ls_imagine.jump_labels.JumpLabeler.gate_spread`): "step", the std of
    one-step score changes, the scale at which a jump would arrive at once (Δ = 1); "score",
    LS-Imagine's std of the score itself, which rejects every zoom on HarvestSand
    (docs/decisions.md "CPP's jump labels on every task")."""
    window_mode: str = "fixed"
    """'fixed' (divide by N_r, literal Eq. 23) or 'available' (divide by the steps seen this episode)."""

    def __post_init__(self):
        if self.uncertainty_norm not in UNCERTAINTY_NORMS:
            raise ValueError(f"unknown uncertainty_norm {self.uncertainty_norm!r}; valid: {', '.join(UNCERTAINTY_NORMS)}")
        self.score_range = check_score_range(self.score_range)


def peak_near_center(aff_map: np.ndarray, tolerance: float) -> bool:
    """Is the argmax of an (H, W) map within tolerance*H rows and tolerance*W columns of the centre?

    The centre is ((H-1)/2, (W-1)/2); ties for the maximum take the first in row-major order.
    """
    M = np.asarray(aff_map)
    if M.ndim != 2:
        raise ValueError(f"affordance map must be (H, W), got shape {M.shape}")
    H, W = M.shape
    y, x = np.unravel_index(int(np.argmax(M)), M.shape)
    return abs(y - (H - 1) / 2.0) <= tolerance * H and abs(x - (W - 1) / 2.0) <= tolerance * W


def jump_flag(aff_map: np.ndarray, theta: float, tolerance: float) -> bool:
    """Eq. 12: j_t = I[max(M_t) > theta_t] and the peak is near the image centre (docs/design.md "Jump flag")."""
    M = np.asarray(aff_map)
    return bool(float(M.max()) > theta and peak_near_center(M, tolerance))


class Regulator:
    """Stateful UMPR for one env."""

    def __init__(self, cfg: RegulatorConfig | None = None):
        self.cfg = cfg or RegulatorConfig()
        self._rewards: deque = deque(maxlen=self.cfg.reward_window)
        self.u_bar = 0.0
        self.u_var = 0.0
        self.u_count = 0
        self.reset()

    def reset(self) -> None:
        """Start of an episode: empty reward window, stagnation counter 0 (U_bar is kept)."""
        self._rewards.clear()
        self.counter = 0
        self.uncertainty = 0.0
        self.eps_trend = 0.0
        self.r_bar = 0.0
        self.trend = 0.0
        self.stagnation = 0.0
        self.u_term = 0.0
        self.theta = 0.0

    # ---------------------------------------------------------------- pieces
    def trend_adjustment(self, r_bar: float) -> float:
        """Eq. 26."""
        c = self.cfg
        if r_bar < c.trend_low:
            return -c.trend_adjust
        if r_bar > c.trend_high:
            return c.trend_adjust
        return 0.0

    def _update_u_stats(self, u: float) -> None:
        """Running mean and variance of U including U_t (exact, then exponentially weighted)."""
        self.u_count += 1
        w = max(1.0 / self.u_count, 1.0 - self.cfg.u_bar_decay)
        d = u - self.u_bar
        self.u_bar += w * d
        self.u_var = (1.0 - w) * (self.u_var + w * d * d)

    def uncertainty_term(self, u: float) -> float:
        """lambda_U clip(z, -1, 1), z = (U - U_bar) / sd(U) ("zscore") or U / U_bar - 1 ("ratio");
        0 while the statistic is undefined (no spread, U_bar = 0)."""
        if self.cfg.uncertainty_norm == "zscore":
            sd = math.sqrt(self.u_var)
            z = (u - self.u_bar) / sd if sd > 1e-12 else 0.0
        else:
            z = u / self.u_bar - 1.0 if self.u_bar > 1e-12 else 0.0
        return self.cfg.lambda_u * float(np.clip(z, -1.0, 1.0))

    # ---------------------------------------------------------------- step
    def update(self, cognitive_reward: float, obs_error: float, reward_error: float, theta_base: float) -> float:
        """One env step; returns theta_t (Eq. 25 plus the uncertainty term)."""
        c = self.cfg
        r = float(cognitive_reward)
        self._rewards.append(r)
        self.r_bar = window_mean(self._rewards, c.reward_window, c.window_mode)
        # Eq. 23: eps_trend = |mean of the last N_r rewards - r_threshold|
        self.eps_trend = abs(self.r_bar - c.r_threshold)
        # Eq. 24
        self.uncertainty = c.w_obs * float(obs_error) + c.w_reward * float(reward_error) + c.w_trend * self.eps_trend
        self._update_u_stats(self.uncertainty)
        # Eq. 28, then Eq. 27
        self.counter = 0 if r > c.stagnation_reward else self.counter + 1
        self.stagnation = min(c.stagnation_max, c.stagnation_rate * self.counter)
        self.trend = self.trend_adjustment(self.r_bar)  # Eq. 26
        self.u_term = self.uncertainty_term(self.uncertainty)
        if c.modulate:  # Eq. 25 (+ Eq. 12's U term; lambda_U = 0 is the literal Eq. 25)
            self.theta = float(theta_base) + self.trend - self.stagnation - self.u_term
        else:           # cpp_no_umpr
            self.theta = float(theta_base)
        return self.theta

    def jump(self, aff_map: np.ndarray) -> bool:
        """Eq. 12 with this step's theta_t."""
        return jump_flag(aff_map, self.theta, self.cfg.center_tolerance)

    # ---------------------------------------------------------------- checkpoint
    _SCALARS = ("counter", "uncertainty", "eps_trend", "r_bar", "trend", "stagnation", "u_term", "theta",
                "u_bar", "u_var", "u_count")

    def state_dict(self) -> dict:
        out = {k: (int(getattr(self, k)) if k in ("counter", "u_count") else float(getattr(self, k)))
               for k in self._SCALARS}
        out["rewards"] = np.asarray(self._rewards, dtype=np.float64)
        out["reward_window"] = int(self.cfg.reward_window)
        return out

    def load_state_dict(self, state: dict) -> None:
        if int(state["reward_window"]) != self.cfg.reward_window:
            raise ValueError(f"Regulator state has reward_window={state['reward_window']}, "
                             f"config has {self.cfg.reward_window}")
        rewards = np.asarray(state["rewards"], dtype=np.float64).reshape(-1)
        if rewards.shape[0] > self.cfg.reward_window:
            raise ValueError(f"Regulator state has {rewards.shape[0]} rewards, window is {self.cfg.reward_window}")
        for k in self._SCALARS:
            setattr(self, k, int(state[k]) if k in ("counter", "u_count") else float(state[k]))
        self._rewards.clear()
        self._rewards.extend(float(x) for x in rewards)
