import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from racer_real.actor.config import VIEW_NAMES
from racer_real.actor.decode import bins_to_quat, decode_rotation, decode_translation, decode_waypoints, quat_to_bins
from racer_real.actor.render import Cube, heatmap_targets, view_matrices
from racer_real.contracts import SceneBounds


@pytest.mark.parametrize("views,size", [(("top", "front", "left"), 64), (VIEW_NAMES, 220), (("front", "right", "top"), 33)])
def test_translation_decoding_inverts_encoding_within_a_voxel(views, size):
    cube = Cube(SceneBounds())
    rng = np.random.default_rng(0)
    p = rng.uniform(SceneBounds().lower, SceneBounds().upper, size=(16, 3))
    M = view_matrices(views)
    targets = heatmap_targets(cube.to_cube(torch.tensor(p, dtype=torch.float32)), M, size, 1.5)
    decoded = decode_translation(torch.log(targets), M, cube).numpy()
    err = np.abs(decoded - p).max()
    assert err < cube.voxel_m(size), (err, cube.voxel_m(size))
    assert err < 0.1 * cube.voxel_m(size)  # the parabola refinement is exact for Gaussian targets, up to rounding


@pytest.mark.parametrize("centred", [False, True])
def test_euler_bins_round_trip_to_the_bin_centre(centred):
    quats = Rotation.random(200, random_state=2).as_quat()
    bins = quat_to_bins(quats, 72, centred)
    assert bins.min() >= 0 and bins.max() < 72
    back = bins_to_quat(bins, 72, centred)
    assert np.array_equal(quat_to_bins(back, 72, centred), bins)
    e_true = Rotation.from_quat(quats).as_euler("xyz", degrees=True)
    e_back = Rotation.from_quat(back).as_euler("xyz", degrees=True)
    diff = (e_back - e_true + 180) % 360 - 180
    assert np.abs(diff).max() <= 2.5 + 1e-6  # half a 5-degree bin on each axis


def test_centred_bins_decode_a_top_down_grasp_exactly():
    # Roll 180, pitch 0: every top-down grasp. Edge-aligned bins put both on a bin edge, so the
    # label's one-hot bin decodes 2.5 degrees off on each; centred bins give the label back.
    top_down = Rotation.from_euler("xyz", [[180.0, 0.0, 30.0]], degrees=True)
    errors = {}
    for centred in (False, True):
        bins = quat_to_bins(top_down.as_quat(), 72, centred)
        one_hot = torch.full((1, 3, 72), -10.0)
        one_hot[0, torch.arange(3), torch.from_numpy(bins[0])] = 10.0
        decoded = Rotation.from_quat(decode_rotation(one_hot, centred))
        errors[centred] = np.degrees((decoded * top_down.inv()).magnitude()[0])
    assert errors[False] > 4.0  # 2.5 degrees on each of the three axes (30 is an edge too)
    assert errors[True] < 0.01


def test_rotation_decodes_between_bin_centres():
    # Log-probabilities of a Gaussian over each axis's bins, peaked between centres, one next to the
    # +-180 degree seam: the parabola through the best bin and its wrapped neighbours finds the peak.
    true_deg = np.array([[12.3, -179.2, 177.9], [-46.0, 0.6, 91.1]])
    centres = -180 + (np.arange(72) + 0.5) * 5.0
    gap = (centres[None, None] - true_deg[..., None] + 180) % 360 - 180
    logits = torch.tensor(-0.5 * (gap / 5.0) ** 2, dtype=torch.float32)
    decoded = Rotation.from_quat(decode_rotation(logits)).as_euler("xyz", degrees=True)
    expected = Rotation.from_euler("xyz", true_deg, degrees=True).as_euler("xyz", degrees=True)
    assert np.abs((decoded - expected + 180) % 360 - 180).max() < 0.05
    one_hot = torch.full((1, 3, 72), -10.0)
    one_hot[0, :, 36] = 10.0  # symmetric neighbours: the bin centre, 2.5 degrees
    assert np.allclose(Rotation.from_quat(decode_rotation(one_hot)).as_euler("xyz", degrees=True), 2.5)


def test_outputs_decode_to_waypoints():
    cube = Cube(SceneBounds())
    M = view_matrices(("top", "front", "left"))
    p = torch.tensor([[0.6, -0.1, 0.2]])
    heat = torch.log(heatmap_targets(cube.to_cube(p), M, 64, 1.5))
    rot = torch.full((1, 3, 72), -10.0)
    rot[0, :, 36] = 10.0  # bin 36 covers [0, 5) degrees on every axis
    wp = decode_waypoints({"heatmap": heat, "rotation": rot, "gripper": torch.tensor([[0.0, 1.0]]),
                           "collision": torch.tensor([[1.0, 0.0]])}, M, cube)[0]
    assert np.allclose(wp.position, [0.6, -0.1, 0.2], atol=1e-3)
    assert np.degrees(Rotation.from_quat(wp.quat_xyzw).magnitude()) < 4.4
    assert wp.gripper_open and not wp.ignore_collision
