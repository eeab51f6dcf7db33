"""The page's panel modules on their own: the browsers' cameras and the training page's controls."""

from __future__ import annotations

import contextlib
from types import SimpleNamespace

import numpy as np
import pytest
import viser

from cpp_mujoco.viewer import live
from cpp_mujoco.viewer.cameras import ABOVE, BEHIND, LOOK_ABOVE, MIN_MOVE, Cameras


class _Forager:
    def __init__(self):
        self.pos, self.yaw = np.zeros(3), 0.0

    def position(self, data):
        return self.pos


class _Client:
    def __init__(self, client_id):
        self.client_id = client_id
        self.camera = SimpleNamespace(position=np.zeros(3), look_at=np.zeros(3), up_direction=None)

    @contextlib.contextmanager
    def atomic(self):
        yield


class _Server:
    def on_client_connect(self, fn):
        self.connect = fn

    def on_client_disconnect(self, fn):
        self.disconnect = fn


@pytest.fixture
def cameras():
    scene = SimpleNamespace(forager=_Forager(), data=None)
    server = _Server()
    cams = Cameras(server, lambda: scene, lambda fn, *args: fn(*args))  # "env thread": run at once
    return cams, server, scene.forager


def test_a_connecting_client_is_aimed_from_behind_and_follows(cameras):
    cams, server, forager = cameras
    client = _Client(1)
    server.connect(client)
    target = np.array([0.0, 0.0, LOOK_ABOVE])
    np.testing.assert_allclose(client.camera.look_at, target)
    np.testing.assert_allclose(client.camera.position, target + [-BEHIND, 0.0, ABOVE])  # yaw 0 faces +x
    cams.aim()  # the first step after a connect only notes where the forager is
    forager.pos = np.array([2.0, 1.0, 0.0])
    cams.aim()
    np.testing.assert_allclose(client.camera.look_at, target + [2.0, 1.0, 0.0])  # moved with the forager
    forager.pos = forager.pos + [MIN_MOVE / 2, 0.0, 0.0]
    cams.aim()
    np.testing.assert_allclose(client.camera.look_at, target + [2.0, 1.0, 0.0])  # too small a move to send
    cams.follow = False
    forager.pos = np.array([5.0, 5.0, 0.0])
    cams.aim()
    np.testing.assert_allclose(client.camera.look_at, target + [2.0, 1.0, 0.0])
    server.disconnect(client)
    assert cams.clients == {}


def test_a_new_world_is_not_followed_from_the_old_one(cameras):
    cams, server, forager = cameras
    server.connect(_Client(1))
    cams.aim()
    server.disconnect(cams.clients[1])
    forager.pos = np.array([100.0, 0.0, 0.0])  # a reset puts the forager somewhere else, no client watching
    cams.aim(reset=True)
    late = _Client(2)
    server.connect(late)  # aimed at the new world
    aimed = late.camera.look_at.copy()
    cams.aim()
    np.testing.assert_allclose(late.camera.look_at, aimed)  # not shifted by the 100 m between the worlds


def test_the_training_page_locks_the_env_controls():
    v = live.TrainingViewer(live.LiveFeed(), "ShearSheep-v0", port=0)
    try:
        c = v.controls
        assert all(h.disabled for h in (c.seed, c.reset, c.task, c.policy, c.step))
        assert not c.keys_folder.visible and not c.show_affordance.value and not v.show_affordance
        assert v.playing and c.play.label == "Pause"
        c.play.value = True  # a click
        v.sync_now()
        assert not v.playing and c.play.label == "Play" and c.play.icon == viser.Icon.PLAYER_PLAY
        assert "waiting for the trainer" in v.snapshot()["status"]
    finally:
        v.close()
