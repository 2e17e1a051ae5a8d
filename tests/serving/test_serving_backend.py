"""Backend registry and the fixed-waypoint backend."""

import numpy as np
import pytest

from racer_real.errors import ConfigError
from racer_real.serving import FixedWaypointBackend, load_backend
from serving_helpers import write_checkpoint


def test_load_fixed_waypoint_backend(tmp_path):
    ckpt = write_checkpoint(tmp_path / "ckpt", waypoint=[0.4, 0.1, 0.2, 0, 1, 0, 0, 0, 1], instruction="go")
    backend = load_backend(ckpt)
    assert isinstance(backend, FixedWaypointBackend)
    np.testing.assert_allclose(backend._waypoint.position, [0.4, 0.1, 0.2])
    assert backend.handshake_info()["config"]["instruction"] == "go"


@pytest.mark.parametrize("yaml_text, match", [
    ("kind: fixed_waypont\n", "did you mean 'fixed_waypoint'"),
    ("waypoint: [0, 0, 0]\n", "kind"),
    ("kind: fixed_waypoint\nwaypoint: [0.5, 0, 0.3, 1, 0, 0, 0, 1]\n", "9 numbers"),
    ("kind: fixed_waypoint\nwaypoint: [0.5, 0, 0.3, 1, 1, 0, 0, 1, 0]\n", "unit length"),
    ("kind: fixed_waypoint\nwaypoint: [5, 0, 0.3, 1, 0, 0, 0, 1, 0]\n", "outside the scene bounds"),
    ("kind: fixed_waypoint\nwaypiont: []\n", "unknown key 'waypiont'"),
])
def test_bad_backend_yaml_is_refused(tmp_path, yaml_text, match):
    (tmp_path / "backend.yaml").write_text(yaml_text)
    with pytest.raises(ConfigError, match=match):
        load_backend(tmp_path)


def test_missing_backend_yaml(tmp_path):
    with pytest.raises(ConfigError, match="backend.yaml"):
        load_backend(tmp_path)
