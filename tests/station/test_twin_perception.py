import numpy as np

from racer_real.contracts import SceneBounds
from racer_real.perception import observation_to_cloud
from racer_real.station import DrakeStation, load_scenario
from racer_real.tasks.pick_and_place_fruit import FRUITS


def test_known_object_is_found_in_the_cloud_where_the_plant_has_it():
    """The apple's top cap, seen by the D455 with noise off, is centred on the plant's apple pose."""
    scenario = load_scenario(overrides={"camera": {"d455": {"noise": False}}})
    station = DrakeStation(scenario, task="pick_and_place_fruit", seed=0)
    apple = station.body_pose("apple")[:3, 3]
    radius = FRUITS["apple"][1][0]
    lo, hi = apple - [0.05, 0.05, -0.75 * radius], apple + [0.05, 0.05, 1.5 * radius]
    cloud = observation_to_cloud(station.observe(), SceneBounds(lower=tuple(lo), upper=tuple(hi)), voxel_m=0.0,
                                 remove_outliers=False)
    assert len(cloud.points) > 50
    # Expected: the centroid of the part of that cap the camera sees (surface facing the camera).
    rng = np.random.default_rng(0)
    normals = rng.normal(size=(200_000, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    surface = apple + radius * normals
    camera = station.X_BaseCamera[:3, 3]
    to_camera = (camera - surface) / np.linalg.norm(camera - surface, axis=1, keepdims=True)
    facing = np.einsum("ij,ij->i", normals, to_camera)
    seen = (surface[:, 2] > lo[2]) & (facing > 0)
    # Pixels sample the surface by its projected area: weight each patch by how squarely it faces the camera.
    expected = np.average(surface[seen], axis=0, weights=facing[seen])
    np.testing.assert_allclose(cloud.points.mean(axis=0), expected, atol=0.002)
    assert abs(cloud.points[:, 2].max() - (apple[2] + radius)) < 0.002
