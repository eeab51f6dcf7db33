"""The browsers' cameras: each connected client's orbit camera, aimed at the forager.

A client is aimed from behind and above the forager when it connects and at every reset; while
:attr:`Cameras.follow` is on, every client's camera then moves with the forager (its own orbit
angle and distance kept). Reading the forager's pose touches the env, so aiming runs on the
viewer's env thread: connects are queued there through ``submit``.
"""

from __future__ import annotations

import logging
from typing import Any, Callable

import numpy as np
import viser

log = logging.getLogger(__name__)

LOOK_ABOVE = 1.0  # m above the forager's body: the point a camera looks at
BEHIND, ABOVE = 14.0, 10.0  # m behind and above that point: where a freshly aimed camera sits
MIN_MOVE = 0.05  # m the forager moves before the cameras follow (skips messages while it stands)


def forager_view(scene: Any) -> tuple[np.ndarray, np.ndarray]:
    """(target, eye) of a camera behind the forager of ``scene`` (anything with ``forager`` and ``data``)."""
    f = scene.forager
    target = f.position(scene.data).copy() + np.array([0.0, 0.0, LOOK_ABOVE])
    back = -np.array([np.cos(f.yaw), np.sin(f.yaw), 0.0])
    return target, target + BEHIND * back + np.array([0.0, 0.0, ABOVE])


class Cameras:
    """The connected clients (:attr:`clients`, by id) and their cameras.

    ``scene()`` gives the world to aim at, or None while there is none (a training page before its
    first frame); ``submit(fn, *args)`` queues ``fn`` on the env thread."""

    def __init__(self, server: viser.ViserServer, scene: Callable[[], Any], submit: Callable[..., Any]):
        self.clients: dict[int, viser.ClientHandle] = {}
        self.follow = True
        self._scene = scene
        self._submit = submit
        self._target: np.ndarray | None = None  # where the cameras last looked
        server.on_client_connect(self._on_connect)
        server.on_client_disconnect(self._on_disconnect)

    def _on_connect(self, client: viser.ClientHandle) -> None:
        self.clients[client.client_id] = client
        self._submit(self.aim_client, client)

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        self.clients.pop(client.client_id, None)

    def aim_client(self, client: viser.ClientHandle) -> None:
        """Put ``client``'s camera behind the forager (no-op without a world)."""
        try:
            scene = self._scene()
            if scene is None:
                return
            target, eye = forager_view(scene)
            with client.atomic():
                client.camera.up_direction = (0.0, 0.0, 1.0)
                client.camera.position = eye
                client.camera.look_at = target
        except Exception:  # the client left before we got to it, or it came before the first world
            log.debug("could not aim a client camera", exc_info=True)

    def aim(self, reset: bool = False) -> None:
        """After a step: keep every client's orbit centred on the forager (cheap: only when it moved).
        ``reset`` (a new world) aims every client afresh."""
        if reset:
            self._target = None  # a new world: never follow from the old one's forager position
        if not self.clients:
            return
        scene = self._scene()
        if scene is None:
            return
        target, _ = forager_view(scene)
        if self._target is None:
            self._target = target
            if reset:
                for c in list(self.clients.values()):
                    self.aim_client(c)
            return
        delta = target - self._target
        if not self.follow or np.abs(delta).max() < MIN_MOVE:
            return
        self._target = target
        for c in list(self.clients.values()):
            try:
                with c.atomic():
                    c.camera.position = np.asarray(c.camera.position) + delta
                    c.camera.look_at = np.asarray(c.camera.look_at) + delta
            except Exception:
                log.debug("client camera update failed", exc_info=True)
