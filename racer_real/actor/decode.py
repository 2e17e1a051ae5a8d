"""Actor outputs <-> targets: heatmaps -> 3D point, Euler bins <-> quaternion, -> `Waypoint`.

Translation: the views are axis-aligned and their pixel grids line up with the cube's voxel grid
(render.py), so the log-probabilities of all views add up into a (S, S, S) score volume exactly,
without sampling. The best voxel is refined to sub-voxel precision by a parabola through its
neighbours on each axis (exact for the Gaussian targets the heatmaps are trained on).

Rotation: the best Euler bin per axis, refined the same way by a parabola through its two
(circular) neighbours' log-probabilities: 5-degree bins, a 6-degree reach tolerance. Centred bins
(`ActorConfig.rotation_bins_centred`) put 0 and +-180 degrees, where every top-down grasp's roll
and pitch lie, at bin centres; the edge-aligned bins of older checkpoints put them on bin edges,
and a label on an edge decodes half a bin (2.5 degrees) off.
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from racer_real.actor.render import Cube
from racer_real.contracts import Waypoint

EULER_SEQ = "xyz"  # extrinsic x-y-z as RVT (scipy lowercase)


def quat_to_bins(quat_xyzw: np.ndarray, n_bins: int, centred: bool = False) -> np.ndarray:
    """(B, 4) quaternions -> (B, 3) Euler bin indices. Bin i is centred on -180 + i*w degrees
    (`centred`), or covers [-180 + i*w, -180 + (i+1)*w) (the edge-aligned bins of older checkpoints)."""
    euler = Rotation.from_quat(np.asarray(quat_xyzw, dtype=float)).as_euler(EULER_SEQ, degrees=True)
    width = 360 / n_bins
    if centred:
        return (np.round((euler + 180) / width).astype(np.int64) % n_bins)  # +180 and -180: one bin
    return np.clip(np.floor((euler + 180) / width), 0, n_bins - 1).astype(np.int64)


def bins_to_quat(bins: np.ndarray, n_bins: int, centred: bool = False) -> np.ndarray:
    """(B, 3) bin indices -> (B, 4) quaternions (x, y, z, w) of the bin centres, w >= 0; fractional
    indices land between centres."""
    width = 360 / n_bins
    euler = -180 + (np.asarray(bins, dtype=float) + (0.0 if centred else 0.5)) * width
    q = Rotation.from_euler(EULER_SEQ, euler, degrees=True).as_quat()
    return np.where(q[:, 3:] < 0, -q, q)


def parabola_vertex(left: torch.Tensor, centre: torch.Tensor, right: torch.Tensor) -> torch.Tensor:
    """Offset in [-0.5, 0.5] of the vertex of the parabola through (-1, left), (0, centre), (1, right);
    0 where the three scores do not make a peak (flat, or not finite)."""
    curv = left - 2 * centre + right
    ok = (curv < 0) & torch.isfinite(curv)
    return torch.where(ok, (left - right) / (2 * torch.where(ok, curv, -1.0)), 0.0).clamp(-0.5, 0.5)


def decode_rotation(rotation_logits: torch.Tensor, centred: bool = False) -> np.ndarray:
    """(B, 3, n_bins) Euler-bin logits -> (B, 4) quaternions, sub-bin refined."""
    logp = torch.log_softmax(rotation_logits.float(), -1)
    n_bins = logp.shape[-1]
    best = logp.argmax(-1, keepdim=True)  # (B, 3, 1)
    left, centre, right = (logp.gather(-1, (best + shift) % n_bins)[..., 0] for shift in (-1, 0, 1))  # bins wrap
    fractional = best[..., 0].float() + parabola_vertex(left, centre, right)
    return bins_to_quat(fractional.cpu().numpy(), n_bins, centred)


def _view_axes(matrix: torch.Tensor) -> tuple[int, int, int, int]:
    """Which cube axis (and sign) a view's image columns and rows run along."""
    right, down = matrix[0], matrix[1]
    i, j = int(right.abs().argmax()), int(down.abs().argmax())
    return i, int(torch.sign(right[i])), j, int(torch.sign(down[j]))


def score_volume(heatmap_logits: torch.Tensor, view_matrices: torch.Tensor) -> torch.Tensor:
    """(B, V, S, S) heatmap logits -> (B, S, S, S) summed log-probabilities, indexed [x, y, z] voxel."""
    B, V, S, _ = heatmap_logits.shape
    logp = torch.log_softmax(heatmap_logits.flatten(2).float(), -1).view(B, V, S, S)
    volume = torch.zeros(B, S, S, S, device=heatmap_logits.device)
    for v in range(V):
        i, s_i, j, s_j = _view_axes(view_matrices[v])
        m = logp[:, v]  # (B, rows along axis j, cols along axis i)
        if s_i < 0:
            m = m.flip(-1)
        if s_j < 0:
            m = m.flip(-2)
        if j > i:
            m = m.transpose(-1, -2)  # (B, axis min(i, j), axis max(i, j))
        k = 3 - i - j  # the viewing axis, along which this view says nothing
        volume = volume + m.unsqueeze(1 + k)
    return volume


def decode_translation(heatmap_logits: torch.Tensor, view_matrices: torch.Tensor, cube: Cube) -> torch.Tensor:
    """(B, V, S, S) logits -> (B, 3) positions in the base frame, metres."""
    vol = score_volume(heatmap_logits, view_matrices)
    B, S = vol.shape[0], vol.shape[1]
    flat = vol.flatten(1).argmax(1)
    idx = torch.stack([flat // (S * S), (flat // S) % S, flat % S], dim=1)  # (B, 3) voxel indices
    offset = torch.zeros(B, 3, device=vol.device)
    b = torch.arange(B, device=vol.device)
    for axis in range(3):
        lo, hi = idx.clone(), idx.clone()
        lo[:, axis] -= 1
        hi[:, axis] += 1
        inside = (lo[:, axis] >= 0) & (hi[:, axis] < S)
        lo, hi = lo.clamp(0, S - 1), hi.clamp(0, S - 1)
        vertex = parabola_vertex(vol[b, lo[:, 0], lo[:, 1], lo[:, 2]], vol[b, idx[:, 0], idx[:, 1], idx[:, 2]],
                                 vol[b, hi[:, 0], hi[:, 1], hi[:, 2]])
        offset[:, axis] = torch.where(inside, vertex, 0.0)
    q = (idx.float() + 0.5 + offset) * 2 / S - 1
    return cube.to_base(q)


def decode_waypoints(outputs: dict[str, torch.Tensor], view_matrices: torch.Tensor, cube: Cube,
                     centred_bins: bool = False) -> list[Waypoint]:
    position = decode_translation(outputs["heatmap"], view_matrices, cube).cpu().numpy()
    quat = decode_rotation(outputs["rotation"], centred_bins)
    grip = outputs["gripper"].argmax(-1).cpu().numpy()
    coll = outputs["collision"].argmax(-1).cpu().numpy()
    return [Waypoint(position=position[i], quat_xyzw=quat[i], gripper_open=bool(grip[i]),
                     ignore_collision=bool(coll[i])) for i in range(len(position))]
