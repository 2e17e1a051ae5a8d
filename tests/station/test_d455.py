"""The D455 model: intrinsics from the datasheet, Intel's RMS depth error, and the stereo artefacts."""

import dataclasses

import numpy as np
import pytest

from racer_real.errors import ConfigError
from racer_real.station.d455 import D455Config

H, W = 480, 848


def plane(z_m: float) -> np.ndarray:
    return np.full((H, W), z_m, dtype=np.float32)


def test_intrinsics_follow_the_datasheet():
    config = D455Config()
    intr = config.intrinsics()
    assert (intr.width_px, intr.height_px) == (W, H)
    assert intr.fx == pytest.approx(0.5 * W / np.tan(np.radians(87.0) / 2))
    assert intr.fy == pytest.approx(0.5 * H / np.tan(np.radians(58.0) / 2))
    assert config.min_range_m == pytest.approx(0.34, abs=0.005)
    assert config.depth_rms_m(1.0) == pytest.approx(0.0019, abs=0.0001)  # Intel: ~1.9 mm at 1 m, 848 px
    color = dataclasses.replace(config, align_to="color").intrinsics()
    assert (color.width_px, color.height_px) == (1280, 800)
    assert color.fx == pytest.approx(640 / np.tan(np.radians(45.0)))
    # depth registered to colour: noise from the depth imagers, band measured in colour pixels
    out = dataclasses.replace(config, align_to="color").apply_depth_noise(np.ones((800, 1280), np.float32),
                                                                          np.random.default_rng(0))
    band = color.fx * config.baseline_m / 1.0  # 60.8 px
    assert not out[:, : int(band)].any() and (out[:, int(band) + 1:] > 0).all()


@pytest.mark.parametrize("z_m", [0.6, 1.0, 1.5])
def test_depth_rms_matches_intels_formula(z_m):
    config = D455Config()
    out = config.apply_depth_noise(plane(z_m), np.random.default_rng(1))
    measured = out[out > 0]
    assert measured.size > 0.8 * H * W
    rms = np.sqrt(np.mean((measured.astype(np.float64) - z_m) ** 2))
    assert rms == pytest.approx(config.depth_rms_m(z_m), rel=0.15)
    assert abs(measured.mean() - z_m) < 0.2 * config.depth_rms_m(z_m)  # noise, not a bias


def test_disparity_is_quantised_to_an_eighth_pixel():
    config = D455Config(depth_unit_m=1e-5)  # finer output unit so the disparity steps survive it
    out = config.apply_depth_noise(plane(1.0), np.random.default_rng(2))
    fb = config.stereo_focal_px * config.baseline_m
    steps = fb / out[out > 0].astype(np.float64) / config.subpixel_step_px  # disparity in 1/8 px
    assert np.max(np.abs(steps - np.round(steps))) < 0.05
    assert 4 <= len(np.unique(np.round(steps))) <= 20  # a handful of levels around 42.45 px, not a continuum


def test_min_and_max_range_give_zeros():
    config = D455Config()
    rng = np.random.default_rng(3)
    assert not config.apply_depth_noise(plane(0.30), rng).any()
    assert (config.apply_depth_noise(plane(0.36), rng) > 0).mean() > 0.8
    assert not config.apply_depth_noise(plane(6.5), rng).any()


def test_left_band_is_the_disparity_wide():
    config = D455Config()
    z_m = 1.0
    out = config.apply_depth_noise(plane(z_m), np.random.default_rng(4))
    band = config.stereo_focal_px * config.baseline_m / z_m  # 42.4 px at 1 m
    assert not out[:, : int(band)].any()
    assert (out[:, int(band) + 1:] > 0).all()
    near = config.apply_depth_noise(plane(0.6), np.random.default_rng(4))
    assert not near[:, : int(band * z_m / 0.6)].any()  # nearer scene, wider band
    no_band = dataclasses.replace(config, invalid_left_band=False).apply_depth_noise(plane(z_m),
                                                                                     np.random.default_rng(4))
    assert (no_band > 0).all()


def test_occlusion_shadow_and_edge_dropout_beside_a_foreground_box():
    config = D455Config()
    depth = plane(1.2)
    depth[200:280, 400:500] = 0.8  # a box in front of a wall
    out = config.apply_depth_noise(depth, np.random.default_rng(5))
    fb = config.stereo_focal_px * config.baseline_m
    shadow_px = fb / 0.8 - fb / 1.2  # ~17.7 px the right imager cannot see, left of the box
    row = out[240]
    assert not row[400 - int(shadow_px): 400].any()
    assert (row[400 - int(shadow_px) - 5: 400 - int(shadow_px) - 1] > 0).all()
    assert row[500] == 0 and row[499] == 0  # edge dropout on both sides of the right edge
    assert (row[402:498] > 0).all() and (row[502:600] > 0).all()
    assert out[199, 450] == 0 and out[200, 450] == 0 and out[190, 450] > 0


def test_noise_off_returns_the_ideal_depth():
    depth = plane(0.9)
    depth[:, :10] = np.inf  # nothing seen
    depth[5, 100] = np.nan
    depth[6, 100] = 0.2  # too near for the real camera, kept when noise is off
    before = depth.copy()
    out = D455Config(noise=False).apply_depth_noise(depth, np.random.default_rng(0))
    expected = np.where(np.isfinite(before), before, 0)
    np.testing.assert_array_equal(out, expected)
    assert out.dtype == np.float32
    np.testing.assert_array_equal(depth, before)  # the input is untouched


def test_noise_is_deterministic_for_a_seed_and_leaves_the_input_alone():
    config = D455Config()
    depth = plane(1.0)
    depth[:50] = np.inf
    before = depth.copy()
    a = config.apply_depth_noise(depth, np.random.default_rng(7))
    b = config.apply_depth_noise(depth, np.random.default_rng(7))
    c = config.apply_depth_noise(depth, np.random.default_rng(8))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    np.testing.assert_array_equal(depth, before)
    assert not a[:50].any()


def test_bad_config_and_shape_give_clear_errors():
    with pytest.raises(ConfigError, match="align_to"):
        D455Config(align_to="colour")
    with pytest.raises(ConfigError, match="baseline_m"):
        D455Config(baseline_m=0.0)
    with pytest.raises(ConfigError, match="quantisation"):
        D455Config(subpixel_rms_px=0.01)
    with pytest.raises(ValueError, match=r"\(480, 848\)"):
        D455Config().apply_depth_noise(np.ones((10, 10), np.float32), np.random.default_rng(0))
