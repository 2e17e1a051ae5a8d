"""A contact sheet of an episode's keyframes with their labels (transition type, instruction)."""

from __future__ import annotations

import io
import textwrap
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from racer_real.config import atomic_write_bytes
from racer_real.dataset.schema import Episode, Step, TransitionType

COLOURS = {  # border colour per transition type, so failures stand out at a glance
    TransitionType.EXPERT: (46, 139, 87), TransitionType.PERTURBATION: (220, 50, 47),
    TransitionType.INTERMEDIATE: (230, 150, 0), TransitionType.RECOVERY: (38, 110, 210),
    TransitionType.CATASTROPHIC: (120, 0, 120),
}


def _label(index: int, step: Step) -> list[str]:
    lines = [f"#{index} {step.transition_type.value.upper()}  gripper {'open' if step.gripper_open else 'closed'}"]
    if step.action is not None:
        p = step.action.position
        lines.append(f"-> ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) {'open' if step.action.gripper_open else 'close'}")
    else:
        lines.append("(final step)")
    if step.failure_reason:
        lines.append(f"failure: {step.failure_reason}")
    text = step.instructions.rich or step.instructions.simple or step.instructions.heuristic
    if text:
        lines.append(f"\"{text}\"")
    return lines


def render_contact_sheet(episode: Episode, out: str | Path, columns: int = 4, thumb_width_px: int = 320) -> Path:
    """Writes a PNG grid of every step's RGB with its labels underneath; returns the path."""
    font = ImageFont.load_default(size=13)
    line_h, chars = 16, max(20, thumb_width_px // 7)
    tiles = []
    for i, step in enumerate(episode.steps):
        rgb = step.rgb
        h = int(round(rgb.shape[0] * thumb_width_px / rgb.shape[1]))
        thumb = Image.fromarray(np.ascontiguousarray(rgb)).resize((thumb_width_px, h), Image.BILINEAR)
        lines = [w for line in _label(i, step) for w in textwrap.wrap(line, chars)]
        tiles.append((thumb, lines, COLOURS[step.transition_type]))
    text_h = line_h * max(len(lines) for _, lines, _ in tiles) + 8
    border, header_h = 4, 28
    tile_w = thumb_width_px + 2 * border
    tile_h = max(t.height for t, _, _ in tiles) + 2 * border + text_h
    rows = -(-len(tiles) // columns)
    sheet = Image.new("RGB", (columns * tile_w, header_h + rows * tile_h), "white")
    draw = ImageDraw.Draw(sheet)
    title = f"{episode.episode_id or ''}  task {episode.task}  goal: {episode.goal}  ({episode.info.domain.value})"
    draw.text((6, 6), title, fill="black", font=ImageFont.load_default(size=15))
    for k, (thumb, lines, colour) in enumerate(tiles):
        x, y = (k % columns) * tile_w, header_h + (k // columns) * tile_h
        draw.rectangle([x, y, x + tile_w - 1, y + thumb.height + 2 * border - 1], fill=colour)
        sheet.paste(thumb, (x + border, y + border))
        for j, line in enumerate(lines):
            draw.text((x + border, y + thumb.height + 2 * border + 4 + j * line_h), line,
                      fill=colour if j == 0 else "black", font=font)
    buf = io.BytesIO()
    sheet.save(buf, format="PNG")
    atomic_write_bytes(out, buf.getvalue(), fsync=False)
    return Path(out)
