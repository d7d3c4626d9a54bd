"""Still pictures of the walker tasks, drawn from the backend-neutral data (no physics engine).

* :func:`stump_tracks_grid`: Stump Tracks across the task space, one strip per (stump height,
  spacing), the walker at its spawn point;
* :func:`walkers_image`: the short, default and quadrupedal walkers side by side;
* helpers shared with ``docs/make_walker_images.py``: :func:`spawn_poses`, :func:`track_strip`,
  :func:`label`, :func:`stack`.

Needs pygame-ce (the renderer, extra ``box2d`` or ``pymunk``) and pillow (extra ``plot``);
both are imported when a picture is drawn.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from .bodies import Morphology, make_morphology
from .tracks import SCALE, TERRAIN_HEIGHT, Track, hexagon_track, stump_track

__all__ = [
    "label",
    "spawn_poses",
    "stack",
    "stump_tracks_grid",
    "track_strip",
    "walkers_image",
]

#: pixels of ground kept below the ground line in a strip
GROUND_KEPT = 30


def _pil():
    try:
        from PIL import Image, ImageDraw
    except ImportError:  # pragma: no cover - depends on the installation
        raise ImportError("walker pictures need pillow: pip install 'teacher-student-env[plot]'") from None
    return Image, ImageDraw


def _renderer(width: int, height: int):
    from .rendering import WalkerRenderer

    return WalkerRenderer(width=width, height=height)


def spawn_poses(morph: Morphology, track: Track) -> np.ndarray:
    """Body poses ``(n_bodies, 3)`` of ``morph`` standing at the track's spawn point."""
    sx, sy = track.start_x, track.ground_y + morph.spawn_height
    return np.array([(sx + b.offset[0], sy + b.offset[1], b.angle) for b in morph.bodies])


def track_strip(renderer: Any, track: Track, morph: Morphology | None = None,
                poses: np.ndarray | None = None, scroll: float = 0.0):
    """A frame of ``track`` (and a walker) cut just below the ground line, as a PIL image."""
    Image, _ = _pil()
    frame = renderer.draw(track, morph, poses, scroll=scroll)
    ground_row = int(renderer.height - TERRAIN_HEIGHT * SCALE)
    return Image.fromarray(frame[: ground_row + GROUND_KEPT])


def label(img: Any, text: str):
    """``img`` with ``text`` on a white box at its top left (in place; returned)."""
    _, ImageDraw = _pil()
    draw = ImageDraw.Draw(img)
    box = draw.textbbox((6, 5), text)
    draw.rectangle((box[0] - 2, box[1] - 1, box[2] + 2, box[3] + 1), fill=(255, 255, 255))
    draw.text((6, 5), text, fill=(0, 0, 0))
    return img


def stack(images: Sequence[Any], gap: int = 4, columns: int = 1):
    """``images`` in a grid of ``columns`` (row by row) on white, ``gap`` pixels apart."""
    Image, _ = _pil()
    rows = [images[i:i + columns] for i in range(0, len(images), columns)]
    w = max(sum(im.width for im in row) + gap * (len(row) - 1) for row in rows)
    heights = [max(im.height for im in row) for row in rows]
    out = Image.new("RGB", (w, sum(heights) + gap * (len(rows) - 1)), (255, 255, 255))
    y = 0
    for row, h in zip(rows, heights):
        x = 0
        for im in row:
            out.paste(im, (x, y))
            x += im.width + gap
        y += h + gap
    return out


def stump_tracks_grid(
    heights: Sequence[float] = (0.0, 1.5, 3.0),
    spacings: Sequence[float] = (0.5, 2.5, 6.0),
    *,
    walker: str = "default",
    seed: int = 0,
    width: int = 420,
    height: int = 230,
):
    """Stump Tracks across the task space: one row per mean stump height (terrain steps), one
    column per spacing (world units), each strip ``width`` pixels wide with the walker at its
    spawn point and a label naming the task. Returns a PIL image."""
    renderer = _renderer(width, height)
    morph = make_morphology(walker)
    strips = []
    try:
        for h in heights:
            for s in spacings:
                track = stump_track([h, s], seed)
                img = track_strip(renderer, track, morph, spawn_poses(morph, track),
                                  scroll=track.start_x - 2.0)
                strips.append(label(img, f"stump_height={h:g}, stump_spacing={s:g}"))
    finally:
        renderer.close()
    return stack(strips, columns=len(spacings))


def walkers_image(width: int = 1000, height: int = 280, zoom: int = 2):
    """The short, default and quadrupedal walkers standing on flat ground (a PIL image,
    ``520 * zoom`` pixels wide: 1040x360 by default)."""
    if isinstance(zoom, bool) or not isinstance(zoom, int) or not 1 <= zoom <= 8:
        raise ValueError(f"zoom must be an int in [1, 8]; got {zoom!r}")
    Image, _ = _pil()
    renderer = _renderer(width, height)
    track = dataclasses.replace(hexagon_track(np.zeros(12), 0), obstacles=())
    walkers = []
    for name, x in (("short", 5.0), ("default", 9.0), ("quadruped", 14.5)):
        morph = make_morphology(name)
        p = spawn_poses(morph, track)
        p[:, 0] += x - track.start_x
        p[:, 1] -= 0.02  # standing on the ground
        walkers.append((morph, p))
    try:
        frame = renderer.draw(track, *walkers[0], scroll=3.0, more_walkers=walkers[1:])
    finally:
        renderer.close()
    ground_row = int(renderer.height - TERRAIN_HEIGHT * SCALE)
    img = Image.fromarray(frame).crop((0, 30, 520, ground_row + GROUND_KEPT))
    # twice the rendered size (it was 520x180, too small to read beside the other pictures),
    # then the labels, drawn at the final size
    img = img.resize((img.width * zoom, img.height * zoom), Image.LANCZOS)
    _, ImageDraw = _pil()
    draw = ImageDraw.Draw(img)
    try:
        from PIL import ImageFont

        font = ImageFont.load_default(size=11 * zoom)
    except (TypeError, AttributeError, OSError):  # Pillow < 10.1: the fixed bitmap font
        font = None
    for text, x in (("short", 40), ("default", 170), ("quadruped", 330)):
        draw.text((x * zoom, 4), text, fill=(0, 0, 0), font=font)
    return img
