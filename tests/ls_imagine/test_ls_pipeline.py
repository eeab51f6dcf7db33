"""AffordancePipeline wiring: predictor -> score / intrinsic / concentration / zoom -> JumpLabeler."""

import numpy as np
import pytest

from cpp_mujoco.affordance.score import ZoomWindow
from cpp_mujoco.ls_imagine.pipeline import AffordancePipeline


class FakePredictor:
    """Maps from a script; zoomed maps are a constant ``zoom_value``."""

    def __init__(self, maps, zoom_value):
        self.maps = list(maps)
        self.zoom_value = zoom_value
        self.zoom_calls = []

    def predict(self, rgb, task):
        return self.maps.pop(0)

    def predict_zoomed(self, rgb, task, current_maps=None, windows=None):
        self.zoom_calls.append(list(windows))
        return np.full((len(rgb), 64, 64), self.zoom_value, np.float32)


def _spot(value, r=32, c=32):
    m = np.zeros((64, 64), np.float32)
    m[r - 2:r + 2, c - 2:c + 2] = value
    return m


def test_pipeline_jump_and_resolution():
    quiet = np.zeros((1, 64, 64), np.float32)
    seq = [quiet, quiet, _spot(1.0)[None], np.full((1, 64, 64), 0.2, np.float32),
           np.full((1, 64, 64), 0.9, np.float32)]
    pred = FakePredictor(seq, zoom_value=0.5)
    pipe = AffordancePipeline(pred, "HarvestLog-v0", num_envs=1, gamma=0.5)
    rgb = np.zeros((1, 64, 64, 3), np.uint8)
    out0 = pipe.reset_envs(rgb)
    assert not out0.zoom[0] and out0.intrinsic[0] == 0.0
    pipe.step(rgb, [0.0])
    out2 = pipe.step(rgb, [0.0])
    # a 4x4 spot (rows, cols 30..33): concentration > 0 = mean + std of [0, 0]; peak (30, 30)
    # (first argmax), area 16 -> 16x16 window at 30 - 8 = 22
    assert out2.zoom[0] and out2.jump[0] and out2.index[0] == 2
    assert pred.zoom_calls == [[ZoomWindow(22, 22, 16, 16)]]
    assert out2.zoom_score[0] == pytest.approx(0.5)
    out3 = pipe.step(rgb, [1.0])            # score 0.2 < 0.5: pending; u = 1 + 0.01 * 0.2
    assert out3.resolved == [[]]
    out4 = pipe.step(rgb, [0.0])            # score 0.9 > 0.5: Delta 2, G = u_3 = 1.002
    (res,) = out4.resolved[0]
    assert res.index == 2 and res.delta == 2 and res.G == pytest.approx(1.002)
    assert out4.intrinsic[0] == pytest.approx(0.009)


def test_pipeline_end_episode_returns_pending_and_resets_intrinsic():
    quiet = np.zeros((1, 64, 64), np.float32)
    pred = FakePredictor([quiet, quiet, _spot(1.0)[None], np.full((1, 64, 64), 0.3, np.float32)],
                         zoom_value=0.9)
    pipe = AffordancePipeline(pred, 0)
    rgb = np.zeros((1, 64, 64, 3), np.uint8)
    for _ in range(3):
        out = pipe.step(rgb, [0.0])
    assert out.jump[0]
    assert pipe.step(rgb, [0.0]).intrinsic[0] == pytest.approx(0.003)
    assert pipe.end_episode(0) == [2]
    assert pipe.intrinsic.best[0] == 0.0


def test_pipeline_on_real_env_with_shipped_weights():
    import gymnasium as gym
    import torch

    from cpp_mujoco.affordance.predictor import AffordancePredictor
    from cpp_mujoco.envs.oracles import POLICIES

    torch.set_num_threads(1)
    env = gym.make("cpp_mujoco/HarvestLog-v0")
    obs, info = env.reset(seed=11)
    pol = POLICIES["oracle"](env, seed=0)
    pipe = AffordancePipeline(AffordancePredictor.load(), "HarvestLog-v0")
    out = pipe.reset_envs(obs["rgb"][None])
    zooms = 0
    for _ in range(40):
        obs, r, term, trunc, info = env.step(pol(obs, info))
        out = pipe.step(obs["rgb"][None], [r])
        zooms += int(out.zoom[0])
        assert out.maps.shape == (1, 64, 64) and 0 <= out.score[0] <= 1
        if term or trunc:
            break
    env.close()
    assert zooms >= 1
    assert isinstance(pipe.end_episode(0), list)


def test_pipeline_intrinsic_sigma_changes_the_intrinsic_reward_only():
    """intrinsic_sigma weights the score the intrinsic reward is computed from; the score zoom,
    jumps and PACC read keeps the default sigma 0.5."""
    from cpp_mujoco.affordance.score import affordance_score

    seq = [_spot(1.0, c=56)[None], _spot(1.0, c=32)[None]]   # a target turned from the edge to the centre
    rgb = np.zeros((1, 64, 64, 3), np.uint8)
    outs = {}
    for sigma in (0.5, 0.2):
        pipe = AffordancePipeline(FakePredictor(list(seq), zoom_value=0.0), "HarvestLog-v0", gamma=1.0,
                                  intrinsic_scale=1.0, intrinsic_reward="potential", intrinsic_sigma=sigma)
        outs[sigma] = [pipe.reset_envs(rgb), pipe.step(rgb, [0.0])]
    for a, b in zip(*outs.values()):
        np.testing.assert_array_equal(a.score, b.score)
    gain = {sigma: affordance_score(seq[1][0], sigma) - affordance_score(seq[0][0], sigma) for sigma in outs}
    for sigma, (_, turned) in outs.items():
        assert turned.intrinsic[0] == pytest.approx(gain[sigma])
    assert gain[0.2] > 2 * gain[0.5] > 0
