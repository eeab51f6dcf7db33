"""ActionSpec: the one place that knows an action space's kind, refusals, and replay fields."""

import gymnasium as gym
import numpy as np
import pytest

from cpp_mujoco.core.actions import ActionSpec


def test_discrete_spec_field_noop_random_and_check():
    spec = ActionSpec.of(gym.spaces.Discrete(5))
    assert spec == ActionSpec(continuous=False, size=5)
    assert spec.field == ((), np.int64)
    noop = spec.noop(3)
    assert noop.shape == (3,) and noop.dtype == np.int64 and not noop.any()
    draws = spec.random(np.random.default_rng(0), 2000)
    assert draws.shape == (2000,) and np.issubdtype(draws.dtype, np.integer)
    assert set(np.unique(draws)) == set(range(5))  # every action, none outside [0, 5)
    checked = spec.check(np.array([1, 4, 0], np.int32), 3)
    assert checked.dtype == np.int64 and checked.tolist() == [1, 4, 0]
    with pytest.raises(ValueError, match=r"expected actions of shape \(3,\).*int indices < 5.*\(3, 1\)"):
        spec.check(np.zeros((3, 1), np.int64), 3)
    with pytest.raises(ValueError, match=r"\(2,\)"):
        spec.check(np.zeros(2, np.int64), 3)


def test_box_spec_field_noop_random_and_check():
    spec = ActionSpec.of(gym.spaces.Box(-1.0, 1.0, (2,), np.float32))
    assert spec == ActionSpec(continuous=True, size=2)
    assert spec.field == ((2,), np.float32)
    noop = spec.noop(4)
    assert noop.shape == (4, 2) and noop.dtype == np.float32 and not noop.any()
    draws = spec.random(np.random.default_rng(0), 5000)
    assert draws.shape == (5000, 2) and draws.dtype == np.float32
    assert draws.min() >= -1.0 and draws.max() <= 1.0
    assert draws.min() < -0.99 and draws.max() > 0.99 and abs(draws.mean()) < 0.05  # uniform over the box
    checked = spec.check(np.full((3, 2), 0.5, np.float64), 3)
    assert checked.dtype == np.float32 and checked.shape == (3, 2)
    for bad in (np.zeros(3), np.zeros((3, 1)), np.zeros((2, 2)), np.zeros((3, 2, 1))):
        with pytest.raises(ValueError, match=r"expected actions of shape \(3, 2\) \(2-dim float vectors\)"):
            spec.check(bad, 3)


def test_a_box_bounded_by_minus_one_one_in_float64_is_accepted():
    assert ActionSpec.of(gym.spaces.Box(-1.0, 1.0, (3,), np.float64)) == ActionSpec(True, 3)
    low, high = -np.ones(2, np.float32), np.ones(2, np.float32)
    assert ActionSpec.of(gym.spaces.Box(low, high)) == ActionSpec(True, 2)


@pytest.mark.parametrize("space, message", [
    (gym.spaces.Box(-1.0, 1.0, (2, 2), np.float32), r"must be 1-D, got shape \(2, 2\)"),
    (gym.spaces.Box(0.0, 1.0, (2,), np.float32), r"bounded by \[-1, 1\].*gymnasium\.wrappers\.RescaleAction"),
    (gym.spaces.Box(np.array([-1.0, -2.0], np.float32), np.array([1.0, 2.0], np.float32)), "RescaleAction"),
    (gym.spaces.Box(-np.inf, np.inf, (2,), np.float32), "RescaleAction"),
    (gym.spaces.MultiDiscrete([3, 3]), r"unsupported action space.*Discrete\(n\) or a 1-D Box"),
    (gym.spaces.Discrete(4, start=1), "must start at 0, got start=1"),
])
def test_unsupported_spaces_are_refused_with_the_reason(space, message):
    with pytest.raises(ValueError, match=message):
        ActionSpec.of(space)
