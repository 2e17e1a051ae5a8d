"""What a person looks at after a calibration: a summary table, overlays and a residual plot."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from racer_real.calibration.pipeline import CalibrationOutcome, View
from racer_real.calibration.solve import invert, pose_error, project, robot_motions
from racer_real.config import atomic_write_bytes


def method_rows(outcome: CalibrationOutcome, X_truth: np.ndarray | None = None) -> list[dict]:
    """One row per method (and the refined result) with its scores, and errors against `X_truth`."""
    rows = []
    for r in outcome.solution.methods + (outcome.solution.best,):
        row = {"method": r.method, "spread_mm": r.translation_spread_mm, "spread_deg": r.rotation_spread_deg,
               "reprojection_px": r.reprojection_rms_px, "error": r.error}
        if X_truth is not None and not r.error:
            row["truth_mm"], row["truth_deg"] = pose_error(r.X_answer, X_truth)
        rows.append(row)
    return rows


def summary_table(outcome: CalibrationOutcome, X_truth: np.ndarray | None = None) -> str:
    s = outcome.solution
    truth = X_truth is not None
    head = f"{'method':<20}{'spread mm':>10}{'spread deg':>11}{'reproj px':>10}"
    head += f"{'err mm':>9}{'err deg':>9}" if truth else ""
    lines = [head, "-" * len(head)]
    for row in method_rows(outcome, X_truth):
        if row["error"]:
            lines.append(f"{row['method']:<20}failed: {row['error'][:50]}")
            continue
        line = f"{row['method']:<20}{row['spread_mm']:>10.2f}{row['spread_deg']:>11.3f}{row['reprojection_px']:>10.3f}"
        if truth:
            line += f"{row['truth_mm']:>9.2f}{row['truth_deg']:>9.3f}"
        lines.append(line)
    X = s.best.X_answer
    name = "X_BaseCamera" if outcome.mode == "eye_to_hand" else "X_HandCamera"
    lines += ["-" * len(head),
              f"best: {s.best.method}; {len(outcome.poses)} poses used, {len(outcome.skipped)} skipped; "
              f"board scale {s.board_scale:.4f}; 1-sigma {s.uncertainty_mm:.2f} mm / {s.uncertainty_deg:.3f} deg",
              f"{name} xyz [m] = {np.round(X[:3, 3], 4).tolist()}"]
    if outcome.depth_checks:
        offsets = [c.offset_mm for _, c in outcome.depth_checks]
        angles = [c.angle_deg for _, c in outcome.depth_checks]
        lines.append(f"depth check ({len(offsets)} views): board plane offset median {np.median(offsets):+.2f} mm, "
                     f"normal {np.median(angles):.2f} deg")
    for v in outcome.skipped:
        lines.append(f"  skipped {v.name}: {v.reason}")
    for w in s.warnings:
        lines.append(f"  warning: {w}")
    return "\n".join(lines)


def _png(path: Path, image_rgb: np.ndarray) -> Path:
    ok, data = cv2.imencode(".png", cv2.cvtColor(image_rgb, cv2.COLOR_RGB2BGR))
    assert ok
    atomic_write_bytes(path, data.tobytes(), fsync=False)
    return path


def write_overlays(outcome: CalibrationOutcome, views: list[View], path: Path, max_poses: int = 4) -> Path:
    """Detected corners (green circles) vs corners reprojected through the solved calibration (red
    crosses), for the poses with the largest, median and smallest error."""
    best = outcome.solution.best
    by_name = {v.name: v for v in views}
    motions = robot_motions(list(outcome.poses), outcome.mode)
    projected = project(list(outcome.poses), motions, best.Y, best.Z, outcome.intrinsics)
    order = np.argsort(best.per_pose_px)[::-1]
    picks = list(dict.fromkeys([order[0], order[len(order) // 2], order[-1], *order]))[:max_poses]
    tiles = []
    for k in picks:
        pose = outcome.poses[k]
        image = by_name[pose.name].rgb.copy()
        for p in pose.image_points:
            cv2.circle(image, tuple(int(round(c)) for c in p), 4, (0, 200, 0), 1, cv2.LINE_AA)
        for q in projected[k]:
            cv2.drawMarker(image, tuple(int(round(c)) for c in q), (230, 0, 0), cv2.MARKER_CROSS, 6, 1)
        cv2.putText(image, f"{pose.name}: {best.per_pose_px[k]:.2f} px", (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6,
                    (255, 255, 0), 2, cv2.LINE_AA)
        tiles.append(image)
    while len(tiles) % 2:
        tiles.append(np.zeros_like(tiles[0]))
    rows = [np.concatenate(tiles[i:i + 2], axis=1) for i in range(0, len(tiles), 2)]
    return _png(path, np.concatenate(rows, axis=0))


def write_residual_plot(outcome: CalibrationOutcome, path: Path, X_truth: np.ndarray | None = None) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    best = outcome.solution.best
    Yi = invert(best.Y)
    motions = robot_motions(list(outcome.poses), outcome.mode)
    spread = [pose_error(invert(M) @ Yi @ p.X_CameraBoard, best.Z) for p, M in zip(outcome.poses, motions)]
    names = [p.name.replace("pose_", "") for p in outcome.poses]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    axes[0].bar(names, best.per_pose_px)
    axes[0].set(title=f"reprojection RMS per pose ({best.method})", ylabel="px")
    axes[1].bar(names, [s[0] for s in spread], color="tab:orange")
    axes[1].set(title="board-in-hand deviation (PnP vs solution)", ylabel="mm")
    axes[1].twinx().plot(names, [s[1] for s in spread], "k.", label="deg")
    rows = [r for r in method_rows(outcome, X_truth) if not r["error"]]
    key = "truth_mm" if X_truth is not None else "spread_mm"
    axes[2].barh([r["method"] for r in rows], [r[key] for r in rows], color="tab:green")
    axes[2].set(title="error vs ground truth" if X_truth is not None else "board-in-hand spread by method",
                xlabel="mm")
    for ax in axes[:2]:
        ax.tick_params(axis="x", labelrotation=90, labelsize=7)
    fig.tight_layout()
    import io

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=90)
    plt.close(fig)
    atomic_write_bytes(path, buffer.getvalue(), fsync=False)
    return path
