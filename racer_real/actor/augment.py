"""SE(3) augmentation as RVT: one random yaw about +Z through the bounds centre plus a translation,
applied together to the cloud, the end-effector pose (proprioception) and the target waypoint.

Draws whose target leaves the scene bounds are redrawn (up to `tries` times, then that sample is
left unaugmented), so the label always stays inside the volume the heatmaps can express.

Colour jitter (off by default) recolours each sample's cloud as another camera and light would:
one brightness, saturation, hue turn and white-balance cast per sample; the geometry is untouched.
"""

from __future__ import annotations

import math

import torch

from racer_real.actor.render import Cube


def quat_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """(B, 4) xyzw -> (B, 3, 3)."""
    x, y, z, w = (q / q.norm(dim=-1, keepdim=True)).unbind(-1)
    return torch.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
        2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
        2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y),
    ], -1).view(-1, 3, 3)


def matrix_to_quat(R: torch.Tensor) -> torch.Tensor:
    """(B, 3, 3) -> (B, 4) xyzw with w >= 0; uses the largest of the four candidate denominators."""
    m = R
    t = torch.stack([1 + m[:, 0, 0] - m[:, 1, 1] - m[:, 2, 2], 1 - m[:, 0, 0] + m[:, 1, 1] - m[:, 2, 2],
                     1 - m[:, 0, 0] - m[:, 1, 1] + m[:, 2, 2], 1 + m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]], -1)
    cands = torch.stack([
        torch.stack([t[:, 0], m[:, 0, 1] + m[:, 1, 0], m[:, 0, 2] + m[:, 2, 0], m[:, 2, 1] - m[:, 1, 2]], -1),
        torch.stack([m[:, 0, 1] + m[:, 1, 0], t[:, 1], m[:, 1, 2] + m[:, 2, 1], m[:, 0, 2] - m[:, 2, 0]], -1),
        torch.stack([m[:, 0, 2] + m[:, 2, 0], m[:, 1, 2] + m[:, 2, 1], t[:, 2], m[:, 1, 0] - m[:, 0, 1]], -1),
        torch.stack([m[:, 2, 1] - m[:, 1, 2], m[:, 0, 2] - m[:, 2, 0], m[:, 1, 0] - m[:, 0, 1], t[:, 3]], -1),
    ], 1)  # (B, 4 candidates, 4)
    best = t.argmax(-1)
    q = cands[torch.arange(len(R)), best]
    q = q / q.norm(dim=-1, keepdim=True)
    return torch.where(q[:, 3:] < 0, -q, q)


def yaw_matrix(yaw_rad: torch.Tensor) -> torch.Tensor:
    c, s = torch.cos(yaw_rad), torch.sin(yaw_rad)
    o, z = torch.ones_like(c), torch.zeros_like(c)
    return torch.stack([c, -s, z, s, c, z, z, z, o], -1).view(-1, 3, 3)


def draw_se3(target_position: torch.Tensor, cube: Cube, xyz_fraction: float, yaw_deg: float,
             generator: torch.Generator, tries: int = 10) -> tuple[torch.Tensor, torch.Tensor]:
    """Random (B, 3, 3) yaws and (B, 3) shifts that keep each target inside the scene bounds."""
    B = target_position.shape[0]
    size = (cube.upper - cube.lower).cpu()
    center = ((cube.upper + cube.lower) / 2).cpu()
    yaw = torch.zeros(B)
    shift = torch.zeros(B, 3)
    pending = torch.ones(B, dtype=torch.bool)
    for _ in range(tries):
        y = (torch.rand(B, generator=generator) * 2 - 1) * math.radians(yaw_deg)
        t = (torch.rand(B, 3, generator=generator) * 2 - 1) * xyz_fraction * size
        p = torch.einsum("bij,bj->bi", yaw_matrix(y), target_position.cpu() - center) + center + t
        ok = pending & cube.inside_bounds(p)
        yaw = torch.where(ok, y, yaw)
        shift = torch.where(ok[:, None], t, shift)
        pending = pending & ~ok
        if not pending.any():
            break
    return yaw_matrix(yaw), shift  # samples still pending keep the identity


def move_points(points: torch.Tensor, R: torch.Tensor, shift: torch.Tensor, cube: Cube) -> torch.Tensor:
    """(B, ..., 3) base-frame points under the yaw `R` about the bounds centre, then `shift`."""
    B = points.shape[0]
    center = ((cube.upper + cube.lower) / 2).to(points)
    flat = points.reshape(B, -1, 3)
    moved = torch.einsum("bij,bnj->bni", R.to(points), flat - center) + center + shift.to(points)[:, None]
    return moved.reshape(points.shape)


def unmove_points(points: torch.Tensor, R: torch.Tensor, shift: torch.Tensor, cube: Cube) -> torch.Tensor:
    """The inverse of `move_points`."""
    B = points.shape[0]
    center = ((cube.upper + cube.lower) / 2).to(points)
    flat = points.reshape(B, -1, 3) - center - shift.to(points)[:, None]
    return (torch.einsum("bji,bnj->bni", R.to(points), flat) + center).reshape(points.shape)


def move_poses(X: torch.Tensor, R: torch.Tensor, shift: torch.Tensor, cube: Cube) -> torch.Tensor:
    """(B, 4, 4) base-frame poses under the same motion as `move_points` (a new tensor)."""
    moved = X.clone()
    moved[:, :3, :3] = R.to(X) @ X[:, :3, :3]
    moved[:, :3, 3] = move_points(X[:, :3, 3], R, shift, cube)
    return moved


def nearest_home_half_turn(quat: torch.Tensor) -> torch.Tensor:
    """(B, 4) xyzw -> each grasp or the same grasp turned half a turn about its approach axis (+Z_EE),
    whichever is nearer the home grasp: the experts' convention (tasks/grasping.py `closest_yaw`).

    The home grasp points straight down with the TCP's x axis along base +x (a half turn about base
    x, quaternion (1, 0, 0, 0)), so nearness is |q . home| = |x| against |flipped . home| = |y|:
    the half turn q * (0, 0, 1, 0) is (y, -x, w, -z).
    """
    x, y, z, w = quat.unbind(-1)
    flipped = torch.stack([y, -x, w, -z], -1)
    out = torch.where((y.abs() > x.abs())[:, None], flipped, quat)
    return torch.where(out[:, 3:] < 0, -out, out)


def se3_augment(points: torch.Tensor, X_BaseEE: torch.Tensor, target_position: torch.Tensor,
                target_quat: torch.Tensor, cube: Cube, xyz_fraction: float, yaw_deg: float,
                generator: torch.Generator, tries: int = 10, canonical_half_turn: bool = True):
    """points (B, N, 3), X_BaseEE (B, 4, 4), target_position (B, 3), target_quat (B, 4) xyzw, all base frame.

    Returns new tensors (inputs are not modified): points, X_BaseEE, target_position, target_quat.
    `canonical_half_turn`: the turned target is relabelled as the expert would label the turned scene
    (`nearest_home_half_turn`); without it a grasp turned across the convention's edge keeps the
    label 180 degrees from the one the same-looking unturned scene has.
    """
    R, shift = draw_se3(target_position, cube, xyz_fraction, yaw_deg, generator, tries)
    quat = matrix_to_quat(R.to(points) @ quat_to_matrix(target_quat))
    if canonical_half_turn:
        quat = nearest_home_half_turn(quat)
    return (move_points(points, R, shift, cube), move_poses(X_BaseEE, R, shift, cube),
            move_points(target_position, R, shift, cube), quat)


def grey_axis_rotation(angle_rad: torch.Tensor) -> torch.Tensor:
    """(B, 3, 3) rotations of RGB about the grey axis (1, 1, 1): a hue turn that keeps greys grey."""
    k = torch.full((3,), 1 / math.sqrt(3))
    K = torch.tensor([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    c, s = torch.cos(angle_rad)[:, None, None], torch.sin(angle_rad)[:, None, None]
    return c * torch.eye(3) + s * K + (1 - c) * torch.outer(k, k)


def jitter_colours(colors: torch.Tensor, brightness: float, saturation: float, hue_deg: float,
                   channel_gain: float, generator: torch.Generator) -> torch.Tensor:
    """colors (B, N, 3) in 0..1 -> a new tensor, each sample recoloured by its own draw, clipped to 0..1:
    colours x U(1 - brightness, 1 + brightness), distance from each point's grey x U(1 - saturation,
    1 + saturation), a turn about the grey axis by U(-hue_deg, hue_deg), each channel x U(1 - channel_gain,
    1 + channel_gain). All 0 returns `colors` itself and draws nothing from `generator`."""
    if not any((brightness, saturation, hue_deg, channel_gain)):
        return colors
    B = colors.shape[0]

    def scale(x: float, *shape: int) -> torch.Tensor:
        return 1 + (torch.rand(B, *shape, generator=generator) * 2 - 1) * x

    hue = (torch.rand(B, generator=generator) * 2 - 1) * math.radians(hue_deg)
    s, b, gain = scale(saturation), scale(brightness), scale(channel_gain, 3)
    c = colors.cpu()
    grey = c.mean(-1, keepdim=True)
    c = grey + (c - grey) * s[:, None, None]
    c = torch.einsum("bij,bnj->bni", grey_axis_rotation(hue), c)
    c = c * (b[:, None, None] * gain[:, None, :])
    return c.clamp(0, 1).to(colors)
