"""train --view (the live feed and its page) and the checkpoint-policy viewer."""

from __future__ import annotations

import copy
import sys
import time
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "training"))
from training_helpers import train_args  # noqa: E402

from cpp_mujoco.cli import build_parser, train_config_from_args  # noqa: E402
from cpp_mujoco.training import loop  # noqa: E402
from cpp_mujoco.training.config import config_diff  # noqa: E402
from cpp_mujoco.viewer import live  # noqa: E402

STEPS = 160


def _cfg(logdir: Path, view: bool):
    args = build_parser().parse_args(train_args(logdir, steps=STEPS) + ["--no-progress", "--eval-episodes", "1"]
                                     + (["--view", "--view-port", "0"] if view else []))
    return train_config_from_args(args)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """One tiny run with the viewer (through train_with_view, as the CLI calls it) and one without."""
    root = tmp_path_factory.mktemp("live")
    created = []

    class Spy(live.LiveView):
        def __init__(self, *a, **kw):
            super().__init__(*a, **kw)
            created.append(self)

        def close(self):
            time.sleep(0.3)  # let the page take the last frame
            self.snapshot = self.viewer.snapshot()
            super().close()

    mp = pytest.MonkeyPatch()
    mp.setattr(live, "LiveView", Spy)
    try:
        cfg_v = _cfg(root / "view", True)
        assert cfg_v.run.view is True
        report_v = live.train_with_view(cfg_v, port=0)
    finally:
        mp.undo()
    report = loop.train(_cfg(root / "plain", False))
    return {"root": root, "report_v": report_v, "report": report, "live": created[0]}


def test_train_view_feeds_the_page_without_changing_training(runs):
    lv = runs["live"]
    assert lv.feed.frames_in == STEPS + 1  # the reset step and every env step
    assert lv.viewer.frames_shown > 0
    assert lv.viewer.port > 0
    assert lv.feed.hook_seconds / lv.feed.frames_in < 0.005  # the trainer's cost per step
    snap = lv.snapshot
    assert "training" in snap["status"] and "env step" in snap["status"]
    assert snap["static_digest"] and snap["chart_len"] > 0
    assert len(lv.viewer.sync.static) > 0  # env 0's world was mirrored
    for k in ("env_steps", "updates", "episodes"):
        assert runs["report_v"][k] == runs["report"][k]
    assert runs["report_v"]["eval"] == runs["report"]["eval"]  # same learning, same evaluation


def test_view_is_a_runtime_field():
    a = _cfg(Path("/tmp/x"), False).to_dict()
    b = {**a, "run": {**a["run"], "view": True}}
    assert config_diff(a, b) == []
    old = {**a, "run": {k: v for k, v in a["run"].items() if k != "view"}}  # saved before the field existed
    assert config_diff(old, b) == []


class _FakeTrainer:
    def __init__(self, env):
        self.driver = type("D", (), {"envs": type("V", (), {"envs": [env]})()})()
        self.counters = {"env_steps": 0, "updates": 0, "episodes": 0, "successes": 0}


def test_mirror_follows_env0():
    env = gym.make("cpp_mujoco/ShearSheep-v0")
    obs, info = env.reset(seed=1)
    feed = live.LiveFeed()
    trainer = _FakeTrainer(env)
    viewer = live.TrainingViewer(feed, "ShearSheep-v0", port=0)
    try:
        def offer(obs, info, first, reward=0.0):
            step = {"rgb": obs["rgb"][None], "reward": np.array([reward]), "is_first": np.array([first])}
            feed.on_step(trainer, step, {k: np.array([v]) for k, v in info.items() if not isinstance(v, dict)})

        offer(obs, info, True)
        viewer.step()
        digest = viewer.snapshot()["static_digest"]
        rng = np.random.default_rng(0)
        for _ in range(3):  # two dropped frames, the third shown
            for _ in range(3):
                obs, r, *_rest, info = env.step(int(rng.integers(env.action_space.n)))
                offer(obs, info, False, r)
            viewer.step()
        u, m = env.unwrapped.scene, viewer._mirror
        np.testing.assert_allclose(m.forager.position(m.data), u.forager.position(u.data), atol=1e-9)
        np.testing.assert_allclose(m.forager.eye(m.data), u.forager.eye(u.data), atol=1e-9)
        ref = copy.copy(u.data)  # the env's xpos lag its qpos by one step: pose a copy
        mujoco.mj_kinematics(u.model, ref)
        np.testing.assert_allclose(m.data.xpos, ref.xpos, atol=1e-9)
        assert viewer.snapshot()["static_digest"] == digest
        assert viewer.step() == {}  # nothing new: nothing shown
        obs, info = env.reset(seed=2)
        offer(obs, info, True)
        viewer.step()
        assert viewer.snapshot()["static_digest"] != digest  # env 0's new world was rebuilt
    finally:
        viewer.close()
        env.close()


def test_checkpoint_policy_viewer(runs):
    logdir = runs["root"] / "view"
    v = live.checkpoint_viewer(logdir, port=0)
    try:
        assert v.policy_name.startswith("checkpoint@")
        for _ in range(4):
            out = v.step()
            assert 0 <= out["action"] < 12
        rec = v.probe_data.get("reconstruction")
        assert rec is not None and rec.shape[-1] == 3
        assert v.snapshot()["agent_visible"]
        ckpt = Path(v.checkpoint)
    finally:
        v.close()
    v = live.checkpoint_viewer(ckpt, port=0, seed=3)  # a checkpoint folder works too
    try:
        v.step()
        assert v.seed == 3
    finally:
        v.close()


def test_a_cpp_checkpoint_policy_shows_its_cognition():
    """The viewer's checkpoint policy acts through a fork of the agent's cognition and shows the
    acting step's φ, U_t, θ_t and j_t in the agent panels; the run's cognition is left alone."""
    from cpp_mujoco import agents
    from cpp_mujoco.training.config import resolve
    from cpp_mujoco.training.envs import make_task_env

    cfg = resolve({"run.agent": "cpp", "env.max_episode_steps": 20, "run.logdir": "unused"}, ["debug"])
    env = make_task_env(cfg)
    built = agents.build(cfg, env.observation_space, env.action_space)
    run = built.agent.conditioner
    policy = live.CheckpointPolicy(built, reconstruct=False)
    assert policy.state.conditioner is not run
    try:
        obs, info = env.reset(seed=0)
        for _ in range(3):
            obs, _, _, _, info = env.step(policy(obs, info))
        probe = policy.probe()
        assert probe["phase"] in (0, 1, 2) and np.isfinite(probe["U"]) and 0.0 < probe["theta"] < 1.0
        assert isinstance(bool(probe["jump"]), bool)
        assert policy.state.conditioner.observed and not run.observed   # the fork observed, the run did not
        policy.reset()
        assert policy.state.conditioner is not run and not policy.state.conditioner.observed
    finally:
        env.close()
