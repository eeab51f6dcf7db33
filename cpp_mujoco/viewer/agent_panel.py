"""The "Agent" folder: what an attached :class:`~cpp_mujoco.viewer.panels.AgentProbe` shows of the
agent's cognitive state. Hidden while no probe is attached; each element shows only while the
probe gives its key (``AgentProbe``'s docstring lists them)."""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np
import viser
from viser import uplot

from cpp_mujoco.viewer import panels
from cpp_mujoco.viewer.history import History


def _blank() -> np.ndarray:
    return np.zeros((8, 8, 3), np.uint8)


class AgentPanel:
    """Free text, world-model reconstruction, imagination strip (jumps in red), cognitive phase vs
    phase_gt timeline, U_t / theta_t / jump chart and the retrieved memories with their scores."""

    def __init__(self, gui: viser.GuiApi):
        with gui.add_folder("Agent", visible=False) as self.folder:
            self.text = gui.add_markdown("", visible=False)
            self.reconstruction = gui.add_image(_blank(), label="World-model reconstruction", format="png",
                                                visible=False)
            self.imagination = gui.add_image(_blank(), label="Imagination (red: jump)", format="png", visible=False)
            self.timeline = gui.add_image(panels.timeline([[], []]), label="phase (top) vs phase_gt", format="png",
                                          visible=False)
            self.chart = gui.add_uplot(
                data=(np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1)),
                series=(uplot.Series(label="step"), uplot.Series(label="U_t", stroke="#d04a3b", width=2),
                        uplot.Series(label="theta_t", stroke="#3b6fd0", width=2),
                        uplot.Series(label="jump", stroke="#2fa14a", width=1, scale="j")),
                scales={"x": uplot.Scale(time=False, auto=True), "j": uplot.Scale(auto=False, range=(0, 1))},
                title="U_t / theta_t / jump", aspect=2.2, visible=False)
            self.memories = gui.add_image(_blank(), label="Retrieved memories", format="png", visible=False)

    def refresh(self, d: Mapping[str, Any], history: History, attached: bool) -> None:
        """Show the folder while ``attached`` and draw the probe's keys ``d``; the timeline and the
        chart draw from ``history``. The chart stays once shown (its series keep their past)."""
        self.folder.visible = attached
        if not attached:
            return
        if "text" in d:
            self.text.content = str(d["text"])
        self.text.visible = "text" in d
        if "reconstruction" in d:
            self.reconstruction.image = panels.upscale(d["reconstruction"], 256)
        self.reconstruction.visible = "reconstruction" in d
        if "imagination" in d:
            self.imagination.image = panels.strip(np.asarray(d["imagination"]), d.get("imagination_jumps"))
        self.imagination.visible = "imagination" in d
        self._refresh_history(d, history)
        has_memories = "memories" in d and len(d["memories"]) > 0
        if has_memories:
            self.memories.image = panels.strip(np.asarray(d["memories"]), None, size=48, max_frames=8)
            scores = d.get("memory_scores")
            if scores is not None:
                self.memories.label = "Retrieved memories (" + ", ".join(f"{float(s):.2f}" for s in scores) + ")"
        self.memories.visible = has_memories

    def _refresh_history(self, d: Mapping[str, Any], history: History) -> None:
        has_phase = any(p not in (None, "|") for p in history.list("phase"))
        if has_phase:
            self.timeline.image = panels.timeline([history.list("phase"), history.list("phase_gt")],
                                                  width=history.length)
        self.timeline.visible = has_phase
        scalars = any(k in d for k in ("U", "theta", "jump"))
        if scalars:
            self.chart.data = (np.asarray(history.step, np.float64), history.array("U"), history.array("theta"),
                               history.array("jump"))
        self.chart.visible = scalars or self.chart.visible
