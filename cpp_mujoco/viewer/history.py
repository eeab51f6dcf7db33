"""The per-step history behind the page's charts and timelines, and the history panel of the "World"
folder: the current phase_gt, its timeline and the target distance / reward chart.

:func:`push_step` records one env step (the env's info, the agent probe's scalars, the reward);
the history panel and the agent panel (`agent_panel`) draw from the same :class:`History`.
"""

from __future__ import annotations

from collections import deque
from typing import Any, Mapping

import numpy as np
import viser
from viser import uplot

from cpp_mujoco.viewer import panels

# Target distances above this are clipped so that one far target does not flatten the chart.
CHART_MAX_DIST = 60.0


class History:
    """Fixed-length per-step history of named series for the live charts and timelines."""

    def __init__(self, length: int = 256):
        self.length = length
        self.step: deque[int] = deque(maxlen=length)
        self.series: dict[str, deque] = {}

    def push(self, step: int, **values: Any) -> None:
        self.step.append(step)
        for k in set(self.series) | set(values):
            q = self.series.setdefault(k, deque([np.nan] * (len(self.step) - 1), maxlen=self.length))
            q.append(values.get(k, np.nan))

    def array(self, key: str) -> np.ndarray:
        return np.array([np.nan if v is None else float(v) for v in self.series.get(key, [])], np.float64)

    def list(self, key: str) -> list:
        return list(self.series.get(key, []))

    def clear(self) -> None:
        self.step.clear()
        self.series.clear()


def _scalar(v: Any) -> float | None:
    """A probe value (a float, or an array of one) as a float; None stays None (a gap in the chart)."""
    if v is None:
        return None
    return float(np.asarray(v).reshape(-1)[0])


def push_step(history: History, step: int, info: Mapping[str, Any], probe: Mapping[str, Any], reward: float,
              boundary: bool = False) -> None:
    """Record env step ``step``: phase_gt, the probe's phase, the clipped target distance, the reward
    and the probe's U_t, theta_t and jump. ``boundary`` marks an episode start ("|" in the timelines)."""
    dist = float(info.get("target_distance", np.inf))
    history.push(
        step,
        phase_gt="|" if boundary else info.get("phase_gt"),
        phase=("|" if boundary else panels.phase_name(probe.get("phase"))),
        distance=min(dist, CHART_MAX_DIST) if np.isfinite(dist) else np.nan,
        reward=reward,
        U=_scalar(probe.get("U")), theta=_scalar(probe.get("theta")),
        jump=None if probe.get("jump") is None else float(bool(probe.get("jump"))),
    )


class HistoryPanel:
    """The current phase_gt, its timeline and the target distance / reward chart (built in the
    caller's open folder)."""

    def __init__(self, gui: viser.GuiApi):
        self.phase = gui.add_text("phase_gt", initial_value="explore", disabled=True)
        self.timeline = gui.add_image(panels.timeline([[]]), label="phase_gt timeline", format="png")
        self.chart = gui.add_uplot(
            data=(np.zeros(1), np.zeros(1), np.zeros(1)),
            series=(uplot.Series(label="step"),
                    uplot.Series(label="target dist (m)", stroke="#3b6fd0", width=2),
                    uplot.Series(label="reward", stroke="#2fa14a", width=2, scale="r")),
            scales={"x": uplot.Scale(time=False, auto=True), "r": uplot.Scale(auto=False, range=(0, 1))},
            title="Target distance / reward", aspect=2.2)

    def refresh(self, history: History, phase_gt: str) -> None:
        self.phase.value = phase_gt
        self.timeline.image = panels.timeline([history.list("phase_gt")], width=history.length)
        self.chart.data = (np.asarray(history.step, np.float64), history.array("distance"), history.array("reward"))
