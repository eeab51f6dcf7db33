"""r^c, the reward signal of the cognition modules (Eqs. 15, 17, 23, 26-28; docs/cpp.md item 1).

The paper writes r in all of these equations; with a sparse task reward that is 0 on almost every
step, so CPP reads r^c_t = r_ext + s_t, the affordance score s_t added to the extrinsic reward.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

__all__ = ["cognitive_reward", "check_score_range"]


def check_score_range(score_range) -> Optional[tuple]:
    """``None`` or a validated ``(floor, target)`` tuple of floats with floor < target."""
    if score_range is None:
        return None
    floor, target = (float(x) for x in score_range)
    if not target > floor:
        raise ValueError(f"score_range needs floor < target, got {score_range}")
    return floor, target


def cognitive_reward(reward, affordance_score, score_range: Optional[tuple] = None):
    """r^c_t = r_ext + s_t.

    With ``score_range = (floor, target)`` the score enters as ``clip((s - floor) / (target - floor),
    0, 1)``: 0 where the affordance net scores a view with no target near, 1 where the target is in
    reach, so Table 5's and Eqs. 26-28's thresholds (0.05 / 0.2 / 0.4 / 0.7) see a signal on the
    [0, 1] scale they were set for (docs/decisions.md, "PACC calibration")."""
    s = np.asarray(affordance_score, dtype=np.float64)
    if score_range is not None:
        floor, target = score_range
        s = np.clip((s - floor) / (target - floor), 0.0, 1.0)
    return np.asarray(reward, dtype=np.float64) + s
