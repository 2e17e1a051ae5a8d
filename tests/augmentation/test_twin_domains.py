"""Demos recorded in the twin's shifted "real" domain are rolled out again in that domain."""

import json

import numpy as np

from racer_real import augment
from racer_real.dataset import EpisodeStore
from racer_real.recorder.sim import record_expert_episode
from racer_real.station import DrakeStation, load_scenario


def test_a_real_domain_twin_demo_is_augmented_in_the_real_domain_only(tmp_path, capsys):
    station = DrakeStation(load_scenario(domain="real"), task="open_drawer", seed=0)
    source = EpisodeStore(tmp_path / "real15", create=True)
    demo_id = record_expert_episode(station, source, domain="real", rng=np.random.default_rng(0))
    demo = source.load(demo_id)
    assert demo.info.calibration_ref == "sim:real_domain_calibration"
    args = [str(source.root), "--out", str(tmp_path / "aug"), "--candidates", "1", "--keep", "1", "--workers", "1",
            "--no-progress", "--json", str(tmp_path / "aug.json")]

    assert augment.main(args) == 2  # the clean twin would render other images under the same actions
    assert "--domain real" in capsys.readouterr().err
    assert augment.main(args + ["--domain", "real"]) == 0
    result = json.loads((tmp_path / "aug.json").read_text())
    assert result["sources"] == 1 and result["real_checked"] == 0
    written = EpisodeStore(tmp_path / "aug")
    assert len(written) == result["summaries"][0]["kept"] + result["summaries"][0]["catastrophic"] >= 1
    for episode in written:
        assert episode.info.domain.value == "real" and episode.info.parent_id == demo_id
        # Rendered the way the station observes: the calibrated (slightly wrong) camera pose, not the truth.
        assert {s.calibration_ref for s in episode.steps} == {"sim:real_domain_calibration"}
        for step in episode.steps:
            np.testing.assert_allclose(step.X_BaseCamera, demo.steps[0].X_BaseCamera, atol=1e-9)
