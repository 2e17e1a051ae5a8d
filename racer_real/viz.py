"""Pictures a person would rather look at than read: contact sheets of frames with captions."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from racer_real.config import atomic_write_bytes


def _font(size: int):
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1 has no sized default font
        return ImageFont.load_default()


def contact_sheet(images: list[np.ndarray], captions: list[str], out: str | Path, title: str = "",
                  columns: int = 4, thumb_width_px: int = 320) -> Path:
    """A grid of thumbnails, each captioned below, with an optional title; written atomically as PNG."""
    if not images:
        raise ValueError("contact_sheet needs at least one image")
    h, w = images[0].shape[:2]
    tw, th = thumb_width_px, int(round(thumb_width_px * h / w))
    caption_h, title_h = 34, (30 if title else 0)
    rows = (len(images) + columns - 1) // columns
    cols = min(columns, len(images))
    sheet = Image.new("RGB", (cols * tw, title_h + rows * (th + caption_h)), "white")
    draw = ImageDraw.Draw(sheet)
    if title:
        draw.text((6, 6), title, fill="black", font=_font(16))
    for i, (img, caption) in enumerate(zip(images, captions)):
        x, y = (i % columns) * tw, title_h + (i // columns) * (th + caption_h)
        sheet.paste(Image.fromarray(img).resize((tw, th)), (x, y))
        draw.text((x + 4, y + th + 2), caption[:90], fill="black", font=_font(12))
    buffer = io.BytesIO()
    sheet.save(buffer, format="PNG")
    atomic_write_bytes(out, buffer.getvalue())
    return Path(out)
