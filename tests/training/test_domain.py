"""The twin's "real" domain: same task, shifted look, jittered camera, a calibration error in the
reported pose; the "sim" domain is untouched."""

import numpy as np
import pytest

from racer_real.errors import ConfigError
from racer_real.station import DrakeStation, load_scenario
from racer_real.station.domain import DomainConfig, domain_preset, shift_rgba


@pytest.fixture(scope="module")
def views():
    out = {}
    for name in ("sim", "real"):
        station = DrakeStation(load_scenario(domain=name), task="pick_and_place_fruit", seed=3)
        out[name] = (station, station.observe())
    return out


def test_sim_domain_reports_the_true_camera_pose(views):
    station, obs = views["sim"]
    assert np.array_equal(obs.X_BaseCamera, station.X_BaseCamera)
    assert np.array_equal(station.X_BaseCamera, station.scenario.camera.X_BaseCamera())
    assert obs.calibration_ref == "sim:ground_truth"


def test_real_domain_shifts_camera_and_calibration(views):
    station, obs = views["real"]
    nominal = station.scenario.camera.X_BaseCamera()
    jitter_m = np.linalg.norm(station.X_BaseCamera[:3, 3] - nominal[:3, 3])
    assert 0 < jitter_m <= np.sqrt(3) * 0.01
    calibration_m = np.linalg.norm(obs.X_BaseCamera[:3, 3] - station.X_BaseCamera[:3, 3])
    assert calibration_m == pytest.approx(0.005, abs=1e-9)
    assert obs.calibration_ref == "sim:real_domain_calibration"
    assert station.scenario.camera.d455.noise


def test_real_domain_looks_different_but_keeps_the_scene(views):
    sim_rgb, real_rgb = views["sim"][1].rgb.astype(float), views["real"][1].rgb.astype(float)
    assert np.abs(sim_rgb - real_rgb).mean() > 20  # background, table texture, light, colour shifts
    # Same objects in the same places: depth agrees wherever both see something (up to the jitter).
    d_sim, d_real = views["sim"][1].depth_m, views["real"][1].depth_m
    both = (d_sim > 0) & (d_real > 0)
    assert both.mean() > 0.4 and np.median(np.abs(d_sim[both] - d_real[both])) < 0.03


def test_camera_jitter_is_drawn_per_episode(views):
    station = views["real"][0]
    first = station.X_BaseCamera.copy()
    station.reset(seed=4)
    assert not np.allclose(first, station.X_BaseCamera)
    station.reset(seed=3)
    assert np.array_equal(first, station.X_BaseCamera)


def test_colour_shift_keeps_hue_family():
    red = shift_rgba(np.array([0.85, 0.1, 0.1, 1.0]), 12.0, 0.8, 0.9)
    assert red[0] > 2 * max(red[1], red[2]) and red[3] == 1.0


def test_domain_configs_are_checked():
    assert DomainConfig().is_identity and not domain_preset("real").is_identity
    with pytest.raises(ConfigError, match="did you mean .real"):
        domain_preset("rea")
    with pytest.raises(ConfigError, match="camera_jitter_m"):
        DomainConfig(camera_jitter_m=-1)


def test_the_real_domain_splits_into_appearance_and_geometry():
    """real_appearance + real_geometry = real: each half keeps its keys (and the seed), the other's are the sim's."""
    import dataclasses

    from racer_real.station.domain import DOMAIN_NAMES

    real, sim = domain_preset("real"), domain_preset("sim")
    looks, where = domain_preset("real_appearance"), domain_preset("real_geometry")
    assert set(DOMAIN_NAMES) == {"sim", "real", "real_appearance", "real_geometry"}
    for field in dataclasses.fields(DomainConfig):
        if field.name == "name":
            continue
        a, b, r, s = (getattr(c, field.name) for c in (looks, where, real, sim))
        assert r in (a, b) and (a == r or a == s) and (b == r or b == s), field.name
        assert (a == r) != (b == r) or field.name in ("seed", "depth_noise") or r == s, field.name
    assert looks.camera_jitter_m == 0 and looks.lights == real.lights
    assert where.calibration_error_m == real.calibration_error_m and where.lights == ()
    assert [c.episode_label for c in (sim, real, looks, where)] == ["sim", "real", "real", "real"]
