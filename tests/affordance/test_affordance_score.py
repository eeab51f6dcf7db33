"""Affordance score, intrinsic-reward gating, concentration, zoom window: hand-computed values."""

import numpy as np
import pytest

from cpp_mujoco.affordance.score import (
    IntrinsicReward,
    ZoomWindow,
    affordance_score,
    concentration,
    crop_resize,
    excess_kurtosis,
    gaussian_weights,
    peak,
    peak_area,
    peak_near_centre,
    zoom_observation,
    zoom_window,
)


# ---- score --------------------------------------------------------------------------------------
def test_gaussian_3x3_values():
    # sigma = 1.5 px on both axes, centre (1, 1): edge exp(-1/4.5), corner exp(-2/4.5)
    g = gaussian_weights(3, 3)
    assert g[1, 1] == pytest.approx(1.0)
    assert g[0, 1] == pytest.approx(0.8007374029)
    assert g[0, 0] == pytest.approx(0.6411803884)
    assert g.sum() == pytest.approx(6.7676711654)  # 1 + 4 * 0.80074 + 4 * 0.64118


def test_score_hand_values():
    m = np.zeros((3, 3))
    m[1, 1] = 1.0
    assert affordance_score(m) == pytest.approx(0.1477613, abs=1e-7)   # 1 / 6.76767
    m = np.zeros((3, 3))
    m[0, 0] = 1.0
    assert affordance_score(m) == pytest.approx(0.0947417, abs=1e-7)   # 0.64118 / 6.76767
    assert affordance_score(np.full((64, 64), 0.3)) == pytest.approx(0.3)  # constant map -> itself
    assert affordance_score(np.zeros((64, 64))) == 0.0


def test_score_rectangular_sigma_per_axis():
    # H=2, W=4: sigma_r = 1, sigma_c = 2; rows at +-0.5, cols at +-0.5, +-1.5
    m = np.zeros((2, 4))
    m[:, 0] = 1.0
    g_in, g_out = np.exp(-0.125 - 0.03125), np.exp(-0.125 - 0.28125)
    assert affordance_score(m) == pytest.approx(2 * g_out / (4 * g_in + 4 * g_out))
    assert affordance_score(m) == pytest.approx(0.218912, abs=1e-6)  # 2 * .666144 / (4 * (.855345 + .666144))


def test_score_sigma_sharpens_the_centre_weighting():
    """A narrower sigma scores a target at the edge of the view lower relative to one at the centre."""
    centre, edge = _spot_map(32), _spot_map(56)
    for sigma in (0.5, 0.2):   # the spots' column weights (the rows' cancel out); centre column 31.5
        g = lambda cols: np.exp(-(np.array(cols) - 31.5) ** 2 / (2 * (sigma * 64) ** 2)).sum()
        assert affordance_score(edge, sigma) / affordance_score(centre, sigma) == pytest.approx(g([55, 56]) / g([31, 32]))
    assert affordance_score(edge, 0.2) / affordance_score(centre, 0.2) < 0.2 < 0.6 < affordance_score(edge) / affordance_score(centre)


def _spot_map(col: int) -> np.ndarray:
    m = np.zeros((64, 64))
    m[30:34, col - 1:col + 1] = 1.0
    return m


def test_score_batched():
    maps = np.zeros((2, 3, 3))
    maps[0, 1, 1] = 1.0
    maps[1] = 0.5
    np.testing.assert_allclose(affordance_score(maps), [0.1477613, 0.5], rtol=1e-6)


# ---- intrinsic reward gating --------------------------------------------------------------------
def test_intrinsic_reward_gating_sequence():
    r = IntrinsicReward()
    out = [r(s) for s in (0.2, 0.1, 0.3, 0.3, 0.05, 0.31)]
    np.testing.assert_allclose(out, [0.002, 0.0, 0.003, 0.0, 0.0, 0.0031])
    r.reset()
    assert r(0.1) == pytest.approx(0.001)  # best forgotten on reset
    r.reset()
    assert r(0.0) == 0.0                   # a zero map is never rewarded


def test_intrinsic_reward_vector_reset_mask():
    r = IntrinsicReward(num_envs=2)
    np.testing.assert_allclose(r.step(np.array([0.5, 0.2])), [0.005, 0.002])
    np.testing.assert_allclose(r.step(np.array([0.4, 0.4])), [0.0, 0.004])
    r.reset(np.array([True, False]))
    np.testing.assert_allclose(r.step(np.array([0.4, 0.4])), [0.004, 0.0])


def test_potential_intrinsic_reward_sequence_and_reset():
    r = IntrinsicReward(scale=1.0, kind="potential", gamma=0.5)
    out = [r(s) for s in (0.2, 0.4, 0.4, 0.1)]
    # 0 on the first frame, then gamma * s_t - s_{t-1}
    np.testing.assert_allclose(out, [0.0, 0.5 * 0.4 - 0.2, 0.5 * 0.4 - 0.4, 0.5 * 0.1 - 0.4])
    r.reset()
    assert r(0.3) == 0.0                                   # a new episode has no previous frame
    v = IntrinsicReward(num_envs=2, scale=2.0, kind="potential", gamma=1.0)
    v.step(np.array([0.1, 0.2]))
    v.reset(np.array([False, True]))
    np.testing.assert_allclose(v.step(np.array([0.3, 0.3])), [2.0 * (0.3 - 0.1), 0.0])


@pytest.mark.parametrize("kind", ["gated", "potential"])
def test_intrinsic_reward_stream_replays_the_live_rewards(kind):
    """stream() over recorded (num_envs, T) scores gives what step() gave live, resetting at is_first."""
    rng = np.random.default_rng(0)
    scores = rng.random((2, 30))
    first = rng.random((2, 30)) < 0.15
    first[:, 0] = True
    live = IntrinsicReward(num_envs=2, scale=1.0, kind=kind, gamma=0.9)
    expected = np.empty_like(scores)
    for t in range(30):
        live.reset(first[:, t])
        expected[:, t] = live.step(scores[:, t])
    other = IntrinsicReward(num_envs=2, scale=1.0, kind=kind, gamma=0.9)
    other.step(np.array([0.9, 0.9]))                       # state from before is dropped
    np.testing.assert_allclose(other.stream(scores, first), expected)
    # a stream that starts mid-episode (a wrapped ring) starts as an episode does
    first[:, 0] = False
    np.testing.assert_allclose(other.stream(scores, first), expected)


def test_zoomed_intrinsic_reward_as_ls_imagine():
    """intrinsic_on_zoomed (gated): scale * s' where the zoomed score beats the episode's best score,
    the current frame's included, and the episode's best rewarded zoomed score; 0 where not zoomed."""
    r = IntrinsicReward(num_envs=1, scale=0.01)
    rows = [  # (s_t, s'_t, zoomed) -> expected zoomed reward
        (0.2, 0.5, True, 0.005),    # beats best 0.2 (s_t counts) and no zoom yet
        (0.1, 0.4, True, 0.0),      # beats best 0.2 but not the zoomed best 0.5
        (0.3, 0.9, False, 0.0),     # not zoomed: nothing, and the zoomed best stays 0.5
        (0.6, 0.55, True, 0.0),     # s_t = 0.6 raises the best above s'
        (0.1, 0.7, True, 0.007),
    ]
    for s, z, on, want in rows:
        previous = r.best.copy()
        r.step(np.array([s]))
        assert r.zoomed(previous, np.array([s]), np.array([z]), np.array([on]))[0] == pytest.approx(want), (s, z, on)
    r.reset()
    previous = r.best.copy()
    r.step(np.array([0.0]))
    assert r.zoomed(previous, np.array([0.0]), np.array([0.4]), np.array([True]))[0] == pytest.approx(0.004)
    # potential: the shaping of the zoomed frame in place of o_t, gamma s' - s_{t-1}; 0 on a first frame.
    p = IntrinsicReward(num_envs=1, scale=1.0, kind="potential", gamma=0.5)
    previous = p.best.copy()
    p.step(np.array([0.2]))
    assert p.zoomed(previous, np.array([0.2]), np.array([0.8]), np.array([True]))[0] == 0.0
    previous = p.best.copy()
    p.step(np.array([0.1]))
    assert p.zoomed(previous, np.array([0.1]), np.array([0.8]), np.array([True]))[0] == pytest.approx(0.5 * 0.8 - 0.2)


def test_zoomed_stream_replays_the_live_zoomed_rewards():
    rng = np.random.default_rng(3)
    scores, zooms = rng.random((2, 40)), rng.random((2, 40))
    zoomed, first = rng.random((2, 40)) < 0.4, rng.random((2, 40)) < 0.1
    live = IntrinsicReward(num_envs=2, scale=0.01)
    want = np.zeros((2, 40))
    for t in range(40):
        live.reset(first[:, t])
        previous = live.best.copy()
        live.step(scores[:, t])
        want[:, t] = live.zoomed(previous, scores[:, t], zooms[:, t], zoomed[:, t])
    _, got = IntrinsicReward(num_envs=2, scale=0.01).stream(scores, first, zooms, zoomed)
    np.testing.assert_array_equal(got, want)
    assert (got > 0).any()


def test_intrinsic_reward_state_round_trip_and_refusals():
    r = IntrinsicReward(num_envs=2, scale=1.0, kind="potential")
    r.step(np.array([0.1, 0.2]))
    fresh = IntrinsicReward(num_envs=2, scale=1.0, kind="potential")
    fresh.load_state_dict(r.state_dict())
    np.testing.assert_allclose(fresh.step(np.array([0.2, 0.2])), r.step(np.array([0.2, 0.2])))
    with pytest.raises(ValueError, match="'potential', this one is 'gated'"):
        IntrinsicReward(2).load_state_dict(r.state_dict())
    old = {"best": np.array([0.3]), "scale": 0.01}         # a checkpoint from before `kind` existed
    g = IntrinsicReward()
    g.load_state_dict(old)
    assert g(0.2) == 0.0 and g(0.4) == pytest.approx(0.004)
    with pytest.raises(ValueError, match="valid: gated, potential"):
        IntrinsicReward(kind="dense")


# ---- concentration ------------------------------------------------------------------------------
def test_kurtosis_and_concentration_four_pixels():
    m = np.array([[1.0, 0.0], [0.0, 0.0]])
    # mean 1/4, var 3/16, 4th moment 21/256: kurtosis 7/3, excess -2/3
    assert excess_kurtosis(m) == pytest.approx(-2 / 3)
    # sigmoid(-2/3) * (1 - 1/4) = 0.3392436 * 0.75
    assert concentration(m) == pytest.approx(0.2544327, abs=1e-6)


def test_concentration_sharp_peak_and_constant():
    m = np.zeros((10, 10))
    m[3, 4] = 1.0
    # one-hot over 100 px: excess kurtosis (1 - 6 q (1-q)) / (q (1-q)), q = 0.01 -> 95.0101
    assert excess_kurtosis(m) == pytest.approx(95.010101, abs=1e-5)
    assert concentration(m) == pytest.approx(0.99, abs=1e-9)
    assert concentration(np.full((8, 8), 0.7)) == 0.0
    assert excess_kurtosis(np.full((8, 8), 0.7)) == 0.0


# ---- zoom ---------------------------------------------------------------------------------------
def test_peak_and_area():
    m = np.zeros((64, 64))
    m[10:14, 20:24] = 0.8
    m[12, 22] = 1.0
    assert peak(m) == (12, 22)
    assert peak_area(m) == 16
    assert peak_area(m, rel=0.9) == 1
    assert peak_area(np.zeros((4, 4))) == 0


def test_zoom_window_small_region_hits_min_frac():
    m = np.zeros((64, 64))
    m[10:14, 20:24] = 0.8
    m[12, 22] = 1.0
    # f = sqrt(16 / (0.1 * 4096)) = 0.198 -> clipped to 0.25: 16 x 16 centred on (12, 22)
    assert zoom_window(m) == ZoomWindow(4, 14, 16, 16)


def test_zoom_window_sized_by_area_and_shifted_inside():
    m = np.zeros((64, 64))
    m[40:56, 44:60] = 0.6
    m[50, 55] = 1.0
    # fill 0.25, area 256: f = sqrt(256 / 1024) = 0.5 -> 32 x 32; centred top 34, left 39; shifted to 32, 32
    assert zoom_window(m, fill=0.25) == ZoomWindow(32, 32, 32, 32)
    # default fill 0.1: f = sqrt(256 / 409.6) = 0.7906 -> round(50.6) = 51; top 50 - 25, left 55 - 25,
    # both shifted to 64 - 51 = 13
    assert zoom_window(m) == ZoomWindow(13, 13, 51, 51)
    big = np.ones((64, 64))
    assert zoom_window(big) == ZoomWindow(0, 0, 64, 64)   # area 4096: f clipped to 1, no zoom
    assert zoom_window(np.zeros((64, 64))) == ZoomWindow(0, 0, 16, 16)


def test_zoom_window_keeps_aspect_ratio():
    m = np.zeros((32, 64))
    m[16, 32] = 1.0
    assert zoom_window(m) == ZoomWindow(12, 24, 8, 16)


def test_crop_resize_nearest():
    img = np.arange(16).reshape(4, 4)
    out = crop_resize(img, ZoomWindow(1, 1, 2, 2), mode="nearest")
    np.testing.assert_array_equal(out, [[5, 5, 6, 6], [5, 5, 6, 6], [9, 9, 10, 10], [9, 9, 10, 10]])


def test_crop_resize_bilinear_half_pixel_convention():
    img = np.zeros((4, 4))
    img[0, 0], img[0, 1], img[1, 0], img[1, 1] = 0.0, 10.0, 20.0, 30.0
    out = crop_resize(img, ZoomWindow(0, 0, 2, 2))
    # source coords (i + .5) / 2 - .5 = -.25, .25, .75, 1.25, clamped to [0, 1]
    np.testing.assert_allclose(out, [[0, 2.5, 7.5, 10], [5, 7.5, 12.5, 15],
                                     [15, 17.5, 22.5, 25], [20, 22.5, 27.5, 30]])


def test_zoom_observation_uint8_rgb():
    rgb = np.zeros((64, 64, 3), np.uint8)
    rgb[32:48, 32:48] = (200, 100, 50)
    m = np.zeros((64, 64))
    m[40, 40] = 1.0
    zo, win = zoom_observation(rgb, m)
    assert win == ZoomWindow(32, 32, 16, 16)
    assert zo.dtype == np.uint8 and zo.shape == (64, 64, 3)
    assert (zo == np.array([200, 100, 50], np.uint8)).all()  # the crop is all target: 4x upsampled


def test_peak_near_centre_box():
    def at(r, c):
        m = np.zeros((64, 64))
        m[r, c] = 1.0
        return peak_near_centre(m)
    # |r - 31.5| <= 16 and |c - 31.5| <= 16: rows/cols 16..47
    assert at(16, 47) and at(47, 16) and at(32, 32)
    assert not at(15, 32) and not at(32, 48)
