"""The viewer driven from Python: scene handles and GUI values follow the env."""

from __future__ import annotations

import numpy as np
import pytest

from cpp_mujoco.viewer import AgentProbe, Viewer, panels


@pytest.fixture(scope="module")
def sheep_viewer():
    v = Viewer("ShearSheep-v0", policy="random", seed=0, port=0)
    yield v
    v.close()


def test_port_zero_picks_a_real_port(sheep_viewer):
    assert sheep_viewer.port > 0
    assert sheep_viewer.url.endswith(str(sheep_viewer.port))


def test_sheep_move_and_panels_update(sheep_viewer):
    v = sheep_viewer
    v.reset(seed=1)
    before = v.snapshot()
    assert len(before["bodies"]) >= 1  # one frame per live or parked sheep
    ego0 = np.asarray(v.gui_view.image).copy()
    timeline0 = np.asarray(v.gui_timeline.image).copy()
    infos = [v.step() for _ in range(25)]
    after = v.snapshot()
    moved = [k for k in before["bodies"] if not np.allclose(before["bodies"][k], after["bodies"][k])]
    assert moved, "no sheep moved in 25 steps"
    # The forager frame follows the body, the eye frame the view.
    f = v.unwrapped.scene.forager
    np.testing.assert_allclose(v.sync._forager_frame.position, f.position(v.unwrapped.scene.data), atol=1e-5)
    np.testing.assert_allclose(v.sync._eye_frame.position, f.eye(v.unwrapped.scene.data), atol=1e-5)
    # Phase label, chart and timeline track the steps.
    assert after["phase_gt"] == infos[-1]["phase_gt"]
    assert after["chart_len"] == before["chart_len"] + 25
    assert after["episode_step"] == 25
    assert not np.array_equal(np.asarray(v.gui_timeline.image), timeline0)
    assert not np.array_equal(np.asarray(v.gui_view.image), ego0)
    assert v.gui_view.image.shape == (256, 516, 3) and v.ego_image.shape == (256, 256, 3)
    assert "step 25" in after["status"]
    assert not after["agent_visible"]


def test_reset_with_a_seed_reproduces_the_world(sheep_viewer):
    v = sheep_viewer
    v.reset(seed=7)
    a = v.snapshot()
    terrain_a = v.sync.static["/world/static/terrain"].vertices.copy()
    sent_a = np.asarray(v.sync._static_handles["/world/static/terrain"].vertices).copy()
    bodies_a = a["bodies"]
    v.step()
    v.reset(seed=8)
    b = v.snapshot()
    v.reset(seed=7)
    c = v.snapshot()
    assert a["static_digest"] == c["static_digest"] != b["static_digest"]
    np.testing.assert_array_equal(np.asarray(v.sync._static_handles["/world/static/terrain"].vertices), sent_a)
    np.testing.assert_array_equal(v.sync.static["/world/static/terrain"].vertices, terrain_a)
    for k in bodies_a:
        np.testing.assert_allclose(c["bodies"][k], bodies_a[k])
    assert c["episode_step"] == 0 and c["seed"] == 7


def test_static_meshes_skip_colliders_and_parked_slots(sheep_viewer):
    v = sheep_viewer
    for name, mesh in v.sync.static.items():
        assert mesh.vertices[:, 2].min() > -50, name  # nothing parked at HIDDEN_Z
        assert mesh.faces.max() < len(mesh.vertices)
    assert "/world/static/terrain" in v.sync.static
    assert any("trunk" in n for n in v.sync.static)


class FakeProbe:
    def __init__(self):
        self.t = 0

    def probe(self):
        self.t += 1
        return {
            "reconstruction": np.full((64, 64, 3), 0.5, np.float32),
            "imagination": np.random.default_rng(self.t).integers(0, 255, (6, 64, 64, 3), dtype=np.uint8),
            "imagination_jumps": np.array([0, 0, 1, 0, 0, 1], bool),
            "phase": self.t % 3,
            "U": 0.1 * self.t,
            "theta": 0.5,
            "jump": self.t % 2 == 0,
            "memories": np.zeros((3, 16, 16, 3), np.uint8),
            "memory_scores": [0.9, 0.8, 0.7],
            "affordance": np.ones((64, 64), np.float32),
        }


def test_agent_panels_hidden_without_probe_and_shown_with_one(sheep_viewer):
    v = sheep_viewer
    assert isinstance(FakeProbe(), AgentProbe)
    assert not v.gui_agent_folder.visible
    v.attach_probe(FakeProbe())
    for _ in range(4):
        v.step()
    assert v.gui_agent_folder.visible
    for h in (v.gui_recon, v.gui_imag, v.gui_agent_timeline, v.gui_agent_chart, v.gui_memories):
        assert h.visible
    assert v.affordance_source == "agent" and "agent" in v.gui_view.label
    U = v.gui_agent_chart.data[1]
    np.testing.assert_allclose(U[-4:], [0.2, 0.3, 0.4, 0.5])
    assert v.gui_imag.image.shape[1] > 5 * 64  # six tiles with separators
    v.attach_probe(None)
    v.step()
    assert not v.gui_agent_folder.visible
    assert v.affordance_source == "label"


def test_policy_and_task_switch_and_keyboard():
    v = Viewer("HarvestLog-v0", policy="oracle", seed=3, port=0)
    try:
        v.step()
        v.set_policy("keyboard")
        assert v.policy is None
        yaw = v.unwrapped.scene.forager.yaw
        from cpp_mujoco.envs.forager import ACTIONS
        out = v.step(ACTIONS.index("yaw_left"))
        assert out["action"] == ACTIONS.index("yaw_left")
        assert v.unwrapped.scene.forager.yaw != yaw
        # The GUI dropdown switches the task (the callback runs on the env thread).
        v.gui_task.value = "MineIronOre-v0"
        v.sync_now()
        snap = v.snapshot()
        assert snap["task"] == "MineIronOre-v0" and snap["policy"] == "keyboard"
        assert any("wall" in n for n in v.sync.static)
        assert not v.sync._static_handles["/world/static/ceiling_mesh"].visible
    finally:
        v.close()


def test_background_loop_steps_and_stops():
    v = Viewer("HarvestSand-v0", policy="random", seed=0, port=0, speed=60)
    try:
        v.start()
        import time
        deadline = time.time() + 10
        while v.total_steps < 5 and time.time() < deadline:
            time.sleep(0.05)
        v.stop()
        n = v.total_steps
        assert n >= 5
        time.sleep(0.2)
        assert v.total_steps == n
        v.playing = False
        v.start()
        time.sleep(0.2)
        assert v.total_steps == n
        v.step()  # Python stepping works while the loop idles
        assert v.total_steps == n + 1
    finally:
        v.close()


def test_panel_helpers():
    img = panels.timeline([["explore", "approach", "|", "complete"]], width=8)
    assert img.shape == (12, 8, 3)
    assert tuple(img[0, 0]) == panels.PHASE_COLORS["explore"] and tuple(img[0, 2]) == (255, 255, 255)
    ov = panels.overlay(np.zeros((4, 4, 3), np.uint8), np.ones((2, 2)))
    assert ov.shape == (4, 4, 3) and ov[..., 0].min() > 100
    assert panels.upscale(np.zeros((64, 64, 3), np.uint8), 256).shape == (256, 256, 3)
    s = panels.strip(np.zeros((2, 8, 8, 3), np.uint8), np.array([True, False]), size=16)
    assert s.shape == (16, 34, 3) and tuple(s[0, 0]) == (230, 30, 30)
