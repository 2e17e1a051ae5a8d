import math

import numpy as np
import torch

from actor_synth import scene_samples
from racer_real.actor.augment import (draw_se3, matrix_to_quat, move_points, nearest_home_half_turn, quat_to_matrix,
                                     se3_augment, unmove_points)
from racer_real.actor.data import collate
from racer_real.actor.render import Cube
from racer_real.contracts import SceneBounds


def test_cloud_pose_and_target_move_as_one_rigid_body():
    bounds = SceneBounds()
    cube = Cube(bounds)
    batch = collate(scene_samples(16, seed=3), max_points=10_000)
    gen = torch.Generator().manual_seed(0)
    pts, X, pos, quat = se3_augment(batch.points, batch.X_BaseEE, batch.target_position, batch.target_quat,
                                    cube, 0.125, 45.0, gen, canonical_half_turn=False)
    assert not torch.equal(pts, batch.points)  # inputs are not modified in place, outputs differ
    for b in range(16):
        # Recover the rigid transform from three cloud points and check everything else obeys it.
        P, Q = batch.points[b].double(), pts[b].double()
        Pc, Qc = P - P.mean(0), Q - Q.mean(0)
        U, _, Vt = torch.linalg.svd(Pc.T @ Qc)
        R = (U @ Vt).T
        t = Q.mean(0) - R @ P.mean(0)
        assert torch.allclose(Q, P @ R.T + t, atol=1e-4)
        yaw = math.degrees(math.atan2(R[1, 0], R[0, 0]))
        assert abs(yaw) <= 45.0 + 1e-3 and torch.allclose(R[2], torch.tensor([0, 0, 1.0], dtype=R.dtype), atol=1e-5)
        assert torch.allclose(pos[b].double(), R @ batch.target_position[b].double() + t, atol=1e-4)
        assert torch.allclose(X[b, :3, 3].double(), R @ batch.X_BaseEE[b, :3, 3].double() + t, atol=1e-4)
        R_target = quat_to_matrix(quat[b:b + 1])[0].double()
        assert torch.allclose(R_target, R @ quat_to_matrix(batch.target_quat[b:b + 1])[0].double(), atol=1e-4)
        assert bounds.contains(pos[b].numpy())
        shift = (Q.mean(0) - P.mean(0))  # includes the rotation about the centre, so only bounded loosely
        assert torch.all(shift.abs() < torch.tensor(bounds.size) * 0.125 + 0.45)


def test_quaternion_matrix_round_trip():
    from scipy.spatial.transform import Rotation

    q = torch.tensor(Rotation.random(100, random_state=0).as_quat(), dtype=torch.float64)
    q = torch.where(q[:, 3:] < 0, -q, q)
    assert torch.allclose(matrix_to_quat(quat_to_matrix(q)), q, atol=1e-9)
    assert np.allclose(quat_to_matrix(q).numpy(), Rotation.from_quat(q.numpy()).as_matrix())


def test_unmove_points_inverts_move_points():
    cube = Cube(SceneBounds())
    # Seeded, and near the bounds' centre: every target (each batch's first point) can be moved.
    centre = (cube.upper + cube.lower) / 2
    points = centre + (torch.rand(3, 50, 3, generator=torch.Generator().manual_seed(1)) - 0.5) * 0.3
    R, shift = draw_se3(points[:, 0], cube, 0.125, 45.0, torch.Generator().manual_seed(0))
    moved = move_points(points, R, shift, cube)
    assert all(not torch.allclose(m, p, atol=1e-3) for m, p in zip(moved, points))
    assert torch.allclose(unmove_points(moved, R, shift, cube), points, atol=1e-5)


def test_turned_grasps_are_relabelled_as_the_expert_labels_them():
    from scipy.spatial.transform import Rotation

    from racer_real.contracts import matrix_to_quat_xyzw
    from racer_real.tasks.grasping import HALF_TURN, closest_yaw
    from racer_real.tasks.scene import top_down_grasp

    def grasp(yaw_deg: float) -> list[float]:
        return list(matrix_to_quat_xyzw(top_down_grasp(np.zeros(3), math.radians(yaw_deg))[:3, :3]))

    # Every yaw the expert can write (nearest home among half turns) is left as it is ...
    labels = torch.tensor([grasp(math.degrees(closest_yaw(math.radians(a), HALF_TURN))) for a in range(-180, 180, 7)],
                          dtype=torch.float64)
    labels = torch.where(labels[:, 3:] < 0, -labels, labels)
    assert torch.allclose(nearest_home_half_turn(labels), labels, atol=1e-12)
    # ... and a grasp at 80 degrees turned by the augmentation's +30 gets the label of one at -70.
    turned = torch.tensor([grasp(110.0)], dtype=torch.float64)
    out = Rotation.from_quat(nearest_home_half_turn(turned).numpy())
    assert (out.inv() * Rotation.from_quat(grasp(-70.0))).magnitude()[0] < 1e-9
    # Tilted grasps too: the answer is the input or its half turn about +Z_EE, whichever is nearer home.
    q = torch.tensor(Rotation.random(200, random_state=1).as_quat())
    home = Rotation.from_quat(grasp(0.0))
    for given, chosen in zip(Rotation.from_quat(q.numpy()), Rotation.from_quat(nearest_home_half_turn(q).numpy())):
        other = given * Rotation.from_euler("z", 180, degrees=True)
        assert min((chosen.inv() * given).magnitude(), (chosen.inv() * other).magnitude()) < 1e-9
        assert (home.inv() * chosen).magnitude() <= min((home.inv() * given).magnitude(),
                                                        (home.inv() * other).magnitude()) + 1e-9


def test_augmented_targets_follow_the_half_turn_convention():
    batch = collate(scene_samples(16, seed=3), max_points=10_000)
    plain = se3_augment(batch.points, batch.X_BaseEE, batch.target_position, batch.target_quat,
                        Cube(SceneBounds()), 0.125, 45.0, torch.Generator().manual_seed(0), canonical_half_turn=False)
    canonical = se3_augment(batch.points, batch.X_BaseEE, batch.target_position, batch.target_quat,
                            Cube(SceneBounds()), 0.125, 45.0, torch.Generator().manual_seed(0))
    assert torch.equal(plain[0], canonical[0]) and torch.equal(plain[2], canonical[2])
    assert torch.allclose(canonical[3], nearest_home_half_turn(plain[3]))


def test_grasp_angle_counts_the_half_turn_as_the_same_grasp():
    from scipy.spatial.transform import Rotation

    from racer_real.dataset.schema import grasp_angle_deg, rotation_angle_deg

    grasp = Rotation.from_euler("xyz", [180, 0, 30], degrees=True)
    for turn, expected in ((0, 0.0), (10, 10.0), (170, 10.0), (180, 0.0), (-95, 85.0)):
        other = grasp * Rotation.from_euler("z", turn, degrees=True)
        assert abs(grasp_angle_deg(grasp.as_quat(), other.as_quat()) - expected) < 1e-6
    tilted = grasp * Rotation.from_euler("x", 20, degrees=True)  # not about the approach axis: no symmetry
    assert abs(grasp_angle_deg(grasp.as_quat(), tilted.as_quat())
               - rotation_angle_deg(grasp.as_quat(), tilted.as_quat())) < 1e-6
