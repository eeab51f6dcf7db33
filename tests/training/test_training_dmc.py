"""dm_control pixel tasks through the same CLI: the suite's continuous actions as a Box in
[-1, 1] by default, a Discrete table of bins on request (env.dmc_bins)."""

import json

import gymnasium as gym
import numpy as np
import pytest
from training_helpers import cli, train_args

from cpp_mujoco.envs.dmc import DMCEnv, action_table
from cpp_mujoco.training.config import resolve
from cpp_mujoco.training.driver import Driver
from cpp_mujoco.training.envs import space_of

CARTPOLE = "dmc/cartpole-swingup"


def test_action_table_joint_and_per_dimension():
    table = action_table(np.array([-1.0]), np.array([1.0]), 3)
    np.testing.assert_allclose(table[:, 0], [-1, 0, 1])
    big = action_table(-np.ones(6), np.ones(6), 3)  # 3**6 > 81: noop + one dimension at a time
    assert big.shape == (13, 6) and (np.count_nonzero(big, axis=1) <= 1).all()



def test_dmc_env_is_continuous_by_default_and_checks_the_action_shape():
    env = DMCEnv(CARTPOLE, action_repeat=1)
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (1,), np.float32)   # cartpole: one actuator
    env.reset(seed=0)
    obs, reward, terminated, truncated, _ = env.step(np.array([0.5], np.float32))
    assert obs["rgb"].shape == (64, 64, 3) and np.isfinite(reward) and not (terminated or truncated)
    np.testing.assert_allclose(env._env.physics.data.ctrl, [0.5])   # cartpole's bounds are [-1, 1] already
    env.step(np.array([7.0]))                                        # out of range: clipped
    np.testing.assert_allclose(env._env.physics.data.ctrl, [1.0])
    for bad in (np.zeros(2, np.float32), np.float32(0.5), np.zeros((1, 1), np.float32)):
        with pytest.raises(ValueError, match=r"expected an action of shape \(1,\) in \[-1, 1\]"):
            env.step(bad)
    # [-1, 1] maps linearly onto the suite's bounds, whatever they are.
    env._low, env._high = np.array([-2.0]), np.array([4.0])
    for unit, physical in ((-1.0, -2.0), (0.0, 1.0), (0.5, 2.5), (1.0, 4.0)):
        np.testing.assert_allclose(env._physics_action(np.array([unit])), [physical])
    env.close()


def test_dmc_bins_give_the_discrete_table():
    env = DMCEnv(CARTPOLE, action_repeat=1, bins=3)
    assert env.action_space == gym.spaces.Discrete(3)
    env.reset(seed=0)
    for index, ctrl in ((0, -1.0), (1, 0.0), (2, 1.0)):
        env.step(index)
        np.testing.assert_allclose(env._env.physics.data.ctrl, [ctrl])
    env.close()


def test_the_run_config_picks_the_action_kind():
    plain = {"run.agent": "dreamerv3", "env.task": CARTPOLE}
    assert resolve(plain).env.dmc_bins is None
    assert space_of(resolve(plain))[1] == gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    assert space_of(resolve({**plain, "env.dmc_bins": 3}))[1] == gym.spaces.Discrete(3)


def test_driver_records_float_actions_and_zero_on_first_steps():
    fns = [lambda: gym.wrappers.TimeLimit(DMCEnv(CARTPOLE, action_repeat=1), 3)] * 2
    driver = Driver(fns)
    assert driver.actions.continuous and driver.actions.size == 1
    step, _ = driver.reset()
    assert step["action"].shape == (2, 1) and step["action"].dtype == np.float32 and not step["action"].any()
    rng = np.random.default_rng(0)
    firsts = 0
    for _ in range(7):   # 3-step episodes: the 4th step of each env is its next episode's first
        sent = rng.uniform(-1, 1, (2, 1)).astype(np.float32)
        step, _, _ = driver.step(sent)
        assert step["action"].shape == (2, 1) and step["action"].dtype == np.float32
        expected = np.where(step["is_first"][:, None], 0.0, sent)
        np.testing.assert_array_equal(step["action"], expected)
        assert not step["reward"][step["is_first"]].any()
        firsts += int(step["is_first"].sum())
    assert firsts == 2
    with pytest.raises(ValueError, match=r"expected actions of shape \(2, 1\)"):
        driver.step(np.zeros(2, np.float32))
    driver.close()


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
