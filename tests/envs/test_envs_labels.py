"""Simulator affordance labels: the per-pixel ``reach`` style and the virtual zoom-in ``zoom`` style."""

import numpy as np
import pytest

from cpp_mujoco.affordance.score import affordance_score
from cpp_mujoco.envs.labels import (
    LABEL_STYLES,
    LabelStyle,
    affordance_label,
    label_style,
)

REACH = 4.5


def _target(depth_m: float, rows=slice(30, 35), cols=slice(31, 33)):
    """A small target (a distant trunk) in the middle of a 64x64 frame at ``depth_m``."""
    mask = np.zeros((64, 64), bool)
    mask[rows, cols] = True
    return mask, np.full((64, 64), depth_m)


def test_reach_style_is_the_closeness_weighted_blurred_mask():
    from scipy.ndimage import gaussian_filter

    mask, depth = _target(12.0)
    expected = gaussian_filter(mask * np.exp(-(12.0 - REACH) / 10.0), sigma=1.0, mode="constant")
    np.testing.assert_allclose(affordance_label(mask, depth, REACH), expected, rtol=1e-6, atol=1e-7)


def test_zoom_style_reaches_distant_targets_and_still_grows_on_approach():
    zoom = LABEL_STYLES["zoom"]
    far_reach = affordance_score(affordance_label(*_target(30.0), REACH))
    far_zoom = affordance_score(affordance_label(*_target(30.0), REACH, zoom))
    assert far_reach < 0.001 < 0.02 < far_zoom          # a 2x5-pixel trunk at 30 m
    # the same trunk nearer: deeper closeness (reach) and, zoomed, a bigger blob as it fills the view
    near_zoom = affordance_score(affordance_label(*_target(8.0, slice(20, 50), slice(28, 38)), REACH, zoom))
    assert near_zoom > 2 * far_zoom
    # zoom labels never fall below the per-pixel ones, and stay in [0, 1]
    lab_r = affordance_label(*_target(3.0), REACH)
    lab_z = affordance_label(*_target(3.0), REACH, zoom)
    assert (lab_z >= lab_r - 1e-7).all() and lab_z.max() <= 1.0 and lab_z.dtype == np.float32


def test_zoom_window_relevance_uses_the_virtual_distance():
    # a window of side 0.5 halves the distance a target seems to be at: 20 m looks like 10 m
    mask, depth = _target(20.0)
    lab = affordance_label(mask, depth, REACH, LabelStyle(window=0.5))
    assert lab.max() == pytest.approx(np.exp(-(10.0 - REACH) / 10.0), rel=1e-5)


def test_no_target_gives_a_zero_label():
    depth = np.full((64, 64), 5.0)
    for style in LABEL_STYLES.values():
        assert not affordance_label(np.zeros((64, 64), bool), depth, REACH, style).any()


def test_bad_styles_and_shapes_are_refused():
    with pytest.raises(ValueError, match="valid: reach, zoom"):
        label_style("blurry")
    with pytest.raises(ValueError, match="window"):
        LabelStyle(window=1.5)
    with pytest.raises(ValueError, match="decay"):
        LabelStyle(decay=0.0)
    with pytest.raises(ValueError, match="same"):
        affordance_label(np.zeros((64, 64), bool), np.zeros((32, 32)), REACH)
