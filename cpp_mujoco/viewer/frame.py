"""The frame panel of the "World" folder: the forager's egocentric frame and, beside it, the
affordance overlay (the agent's predicted map when its probe gives one, else the simulator label)."""

from __future__ import annotations

from typing import Callable

import numpy as np
import viser

from cpp_mujoco.viewer import panels

FRAME_PX = 256  # the frame and the overlay are each upscaled to about this many pixels


class FramePanel:
    """One image: the frame, a white gap and the overlay (built in the caller's open folder).

    :attr:`ego_image` and :attr:`affordance_image` are the last tiles drawn; :attr:`affordance_source`
    says where the last overlay's map came from ("agent" or "label")."""

    def __init__(self, gui: viser.GuiApi):
        self.view = gui.add_image(np.zeros((FRAME_PX, 2 * FRAME_PX + 4, 3), np.uint8),
                                  label="Egocentric frame | affordance", format="png")
        self.ego_image: np.ndarray | None = None
        self.affordance_image: np.ndarray | None = None
        self.affordance_source = "label"

    def refresh(self, rgb: np.ndarray, agent_map: np.ndarray | None, label_map: Callable[[], np.ndarray],
                show_affordance: bool) -> None:
        """Draw ``rgb``; with ``show_affordance`` also its overlay of ``agent_map``, or of
        ``label_map()`` when the agent gave none (called only then: the label costs a render)."""
        self.ego_image = panels.upscale(rgb, FRAME_PX)
        tiles = [self.ego_image]
        if show_affordance:
            self.affordance_source = "agent" if agent_map is not None else "label"
            amap = agent_map if agent_map is not None else label_map()
            self.affordance_image = panels.upscale(panels.overlay(rgb, amap), FRAME_PX)
            tiles += [np.full((self.ego_image.shape[0], 4, 3), 255, np.uint8), self.affordance_image]
        self.view.image = np.concatenate(tiles, 1)
        self.view.label = ("Egocentric frame | affordance (" + self.affordance_source + ")"
                           if show_affordance else "Egocentric frame")
