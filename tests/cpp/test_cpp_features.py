import numpy as np
import pytest

from cpp_mujoco.cpp import FeatureConfig, FeatureNormalizer, cosine_similarity


def test_first_feature_is_plain_l2_then_centred_by_running_mean():
    fn = FeatureNormalizer(2)
    np.testing.assert_allclose(fn(np.array([3.0, 4.0])), [0.6, 0.8], atol=1e-7)
    # mean is now [3, 4]; [3, 6] - mean = [0, 2] -> [0, 1]
    np.testing.assert_allclose(fn(np.array([3.0, 6.0])), [0.0, 1.0], atol=1e-7)
    np.testing.assert_allclose(fn.mean, [3.0, 5.0])
    # exactly the mean -> zero vector (cosine 0 with everything)
    np.testing.assert_array_equal(fn(np.array([3.0, 5.0])), [0.0, 0.0])


def test_running_mean_switches_from_average_to_ema():
    fn = FeatureNormalizer(1, FeatureConfig(mean_decay=0.5))  # exact mean for 2 samples, then EMA 0.5
    for x, want in [(4.0, 4.0), (0.0, 2.0), (2.0, 2.0), (6.0, 4.0)]:
        fn.update(np.array([x]))
        assert fn.mean[0] == pytest.approx(want)


def test_batch_input_and_no_center_option():
    fn = FeatureNormalizer(3, FeatureConfig(center=False))
    out = fn(np.array([[1.0, 0, 0], [0, 2.0, 0]]))
    np.testing.assert_allclose(out, [[1, 0, 0], [0, 1, 0]])
    with pytest.raises(ValueError):
        fn(np.zeros(4))


def test_centring_removes_the_common_component():
    rng = np.random.default_rng(0)
    emb = np.maximum(rng.normal(size=(400, 64)), 0) + 3.0  # post-activation-like: all positive
    raw = cosine_similarity(emb[0], emb[1:])
    assert raw.min() > 0.9
    fn = FeatureNormalizer(64)
    for e in emb[:300]:
        fn(e)
    feats = fn(emb[300:], update=False)
    np.testing.assert_allclose(np.linalg.norm(feats, axis=1), 1.0, atol=1e-5)
    assert np.abs(feats[1:] @ feats[0]).mean() < 0.25


def test_state_dict_round_trip_and_mismatch():
    fn = FeatureNormalizer(4)
    for e in np.arange(12.0).reshape(3, 4):
        fn(e)
    fn2 = FeatureNormalizer(4)
    fn2.load_state_dict(fn.state_dict())
    x = np.array([1.0, -2.0, 0.5, 3.0])
    np.testing.assert_array_equal(fn(x), fn2(x))
    with pytest.raises(ValueError, match="dim"):
        FeatureNormalizer(5).load_state_dict(fn.state_dict())
