import numpy as np
import pytest
import torch

from racer_real.actor.config import VIEW_NAMES
from racer_real.actor.render import Cube, PointRenderer, heatmap_targets, view_matrices
from racer_real.contracts import SceneBounds

BOUNDS = SceneBounds()  # centre (0.5, 0, 0.33), largest extent 0.9 m -> cube half side 0.45 m
S = 90  # 1 cm pixels over the 0.9 m cube


def expected_pixel(view: str, p: np.ndarray) -> tuple[int, int]:
    """(row, col) worked out by hand from each view's definition, independent of the renderer's maths."""
    c, half = np.array(BOUNDS.center), 0.45
    x, y, z = (p - c) / half  # cube coordinates in [-1, 1]
    right, down = {
        "top": (-y, -x),  # looking down, +X (the camera side) at the top, robot's left on the image left
        "front": (y, -z),  # looking at the robot from the camera: its left (+Y) appears on the right
        "back": (-y, -z),
        "left": (-x, -z),  # from +Y: the camera side (+X) on the left
        "right": (x, -z),
    }[view]
    to_px = lambda a: int(np.floor((a + 1) / 2 * S))  # noqa: E731
    return to_px(down), to_px(right)


@pytest.mark.parametrize("p", [(0.623, 0.137, 0.071), (0.204, -0.402, 0.604), (0.503, 0.004, 0.013)])
def test_known_point_lands_on_its_pixel_in_every_view(p):
    p = np.array(p)
    renderer = PointRenderer(VIEW_NAMES, S)
    cube = Cube(BOUNDS)
    q = cube.to_cube(torch.tensor(p, dtype=torch.float32))[None, None]  # (1, 1, 3)
    img = renderer(q, torch.tensor([[[0.2, 0.4, 0.6]]]), torch.ones(1, 1, dtype=torch.bool))
    assert img.shape == (1, len(VIEW_NAMES), 7, S, S)
    for v, name in enumerate(VIEW_NAMES):
        hit = torch.nonzero(img[0, v, 3] > 0).tolist()  # depth channel marks the occupied pixel
        assert hit == [list(expected_pixel(name, p))], name
        r, c = hit[0]
        assert torch.allclose(img[0, v, :3, r, c], torch.tensor([0.2, 0.4, 0.6]))
        assert torch.allclose(img[0, v, 4:, r, c], q[0, 0])  # coordinate channels hold the point


def test_nearest_point_wins_and_padding_is_ignored():
    cube = Cube(BOUNDS)
    high, low = [0.5, 0.1, 0.3], [0.5, 0.1, 0.1]  # same top-view pixel, "high" is nearer the top camera
    pts = cube.to_cube(torch.tensor([[low, high, [0.3, 0.3, 0.3]]]))
    colors = torch.tensor([[[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]])
    valid = torch.tensor([[True, True, False]])  # the third point is padding
    img = PointRenderer(("top", "front"), S)(pts, colors, valid)
    occupied = img[0, 0, 3] > 0
    assert occupied.sum() == 1
    assert torch.equal(img[0, 0, :3][:, occupied].flatten(), torch.tensor([0.0, 1.0, 0.0]))
    assert (img[0, 1, 3] > 0).sum() == 2  # the front view sees both, one above the other


def test_points_outside_the_cube_are_dropped_and_splatting_fills_a_square():
    cube = Cube(BOUNDS)
    pts = cube.to_cube(torch.tensor([[[0.5, 0.0, 0.3], [2.0, 0.0, 0.3]]]))
    img = PointRenderer(("top",), S, point_radius_px=1)(pts, torch.ones(1, 2, 3), torch.ones(1, 2, dtype=torch.bool))
    assert (img[0, 0, 3] > 0).sum() == 9


def test_views_are_right_handed_and_heatmaps_peak_at_the_target():
    M = view_matrices(VIEW_NAMES)
    assert torch.allclose(torch.det(M), torch.ones(len(VIEW_NAMES)))
    p = np.array([0.623, 0.137, 0.071])
    q = Cube(BOUNDS).to_cube(torch.tensor(p, dtype=torch.float32))[None]
    h = heatmap_targets(q, M, S, 1.5)
    assert torch.allclose(h.sum((-1, -2)), torch.ones(1, len(VIEW_NAMES)))
    for v, name in enumerate(VIEW_NAMES):
        peak = divmod(int(h[0, v].argmax()), S)
        assert peak == expected_pixel(name, p), name
