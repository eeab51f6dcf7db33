"""dm_control pixel tasks through the same CLI (discretised actions)."""

import json

import numpy as np
import pytest
from training_helpers import cli, train_args

from cpp_mujoco.envs.dmc import DMCEnv, action_table


def test_action_table_joint_and_per_dimension():
    table = action_table(np.array([-1.0]), np.array([1.0]), 3)
    np.testing.assert_allclose(table[:, 0], [-1, 0, 1])
    big = action_table(-np.ones(6), np.ones(6), 3)  # 3**6 > 81: noop + one dimension at a time
    assert big.shape == (13, 6) and (np.count_nonzero(big, axis=1) <= 1).all()


@pytest.mark.slow
def test_dmc_env_and_smoke_training(tmp_path):
    env = DMCEnv("dmc/cartpole-swingup")
    obs, _ = env.reset(seed=0)
    assert obs["rgb"].shape == (64, 64, 3) and obs["rgb"].std() > 0
    first = obs["rgb"].copy()
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(first, obs["rgb"])  # seeded resets are reproducible
    env.close()
    result = cli(train_args(tmp_path / "dmc", steps=240, extra=["--task", "dmc/cartpole-swingup"]))
    assert result.returncode == 0, result.stdout + result.stderr
    ev = json.loads((tmp_path / "dmc" / "eval.json").read_text())
    assert ev["task"] == "dmc/cartpole-swingup" and ev["episodes"] == 2
    assert np.isfinite(ev["return"]) and ev["return"] > 0  # swingup pays a small reward everywhere
