"""The status lines at the top of the page: what is shown, and where its episode is."""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np
import viser


class StatusPanel:
    """A Markdown block: a head line (the viewer's: task, policy and seed), then the episode, step and
    successes, the phase_gt and target, and the inventory."""

    def __init__(self, gui: viser.GuiApi):
        self.markdown = gui.add_markdown("starting...")

    def refresh(self, head: str, episode: int, episode_step: int, successes: int, info: Mapping[str, Any]) -> None:
        inventory = ", ".join(f"{k} {v}" for k, v in info.get("inventory", {}).items()) or "empty"
        dist = info.get("target_distance", np.inf)
        target = "visible" if info.get("target_visible") else "hidden"
        self.markdown.content = (
            f"{head}  \n"
            f"episode {episode} · step {episode_step} · successes **{successes}** of {episode} finished episodes  \n"
            f"phase_gt **{info.get('phase_gt', '')}** · target {target} ({dist:.1f} m) · "
            f"hit {info.get('hit', 'none')}  \n"
            f"inventory: {inventory}")
