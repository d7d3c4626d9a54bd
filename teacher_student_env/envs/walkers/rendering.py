"""pygame-ce drawing of a walker track from backend-neutral data (shared by every backend).

:class:`WalkerRenderer` draws a :class:`~teacher_student_env.envs.walkers.tracks.Track`, a
:class:`~teacher_student_env.envs.walkers.bodies.Morphology` at the given body poses
(``(n_bodies, 3)`` of ``x, y, angle``, as ``PhysicsWorld.body_poses`` returns) and the lidar
rays. The view is ``width x height`` pixels at 30 pixels per world unit, its left edge at
``scroll`` world units (by default one fifth of the view behind the hull, so frames follow the
walker) and its bottom at ``y = 0``. Headless use needs ``SDL_VIDEODRIVER=dummy`` only for the
``human`` window; ``rgb_array`` frames use an off-screen surface.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .bodies import Morphology
from .tracks import GROUND_FILL, SCALE, TERRAIN_HEIGHT, TERRAIN_STEP, Track

__all__ = ["WalkerRenderer"]

_SKY = (0.9, 0.9, 1.0)
_LIDAR = (1.0, 0.0, 0.0)


def _rgb(c: Sequence[float]) -> tuple[int, int, int]:
    return (round(255 * c[0]), round(255 * c[1]), round(255 * c[2]))


class WalkerRenderer:
    """Draws frames; ``human=True`` also shows them in a window paced at ``fps``.

    Args:
        width, height: frame size in pixels.
        human: open a pygame window and show each frame there.
        fps: frames per second of the window (``human`` only).
        scale: pixels per world unit.
    """

    def __init__(
        self, width: int = 600, height: int = 400, human: bool = False, fps: int = 50,
        scale: float = SCALE,
    ) -> None:
        try:
            import pygame
        except ImportError as exc:  # pragma: no cover - depends on the installation
            raise ImportError(
                "rendering the walkers needs pygame-ce: pip install 'teacher-student-env[box2d]'"
            ) from exc
        self._pg = pygame
        self.width, self.height, self.scale = int(width), int(height), float(scale)
        self.human = human
        self.fps = fps
        self._screen = None
        self._clock = None
        if human:
            pygame.display.init()
            self._screen = pygame.display.set_mode((self.width, self.height))
            pygame.display.set_caption("teacher_student_env walker")
            self._clock = pygame.time.Clock()
        self.surface = pygame.Surface((self.width, self.height))

    def draw(
        self,
        track: Track,
        morphology: Morphology | None = None,
        poses: np.ndarray | None = None,
        lidar_origin: tuple[float, float] | None = None,
        lidar_offsets: Sequence[tuple[float, float]] | None = None,
        lidar_fractions: Sequence[float] | None = None,
        scroll: float | None = None,
        more_walkers: Sequence[tuple[Morphology, np.ndarray]] = (),
    ) -> np.ndarray | None:
        """Draw one frame; return it as ``(height, width, 3)`` uint8 (``None`` in human mode).

        ``scroll`` (world units) is the left edge of the view; by default it follows the hull.
        ``more_walkers``: further ``(morphology, poses)`` pairs drawn after the first (figures).
        """
        pg = self._pg
        surf = self.surface
        view_w = self.width / self.scale
        if scroll is None:
            if poses is not None and morphology is not None:
                scroll = float(poses[morphology.hull][0]) - view_w / 5.0
            else:
                scroll = 0.0
        surf.fill(_rgb(_SKY))
        k, h = self.scale, self.height

        def px(x: float, y: float) -> tuple[float, float]:
            return ((x - scroll) * k, h - y * k)

        # ground: filled band below the line, then the coloured line segments
        ground = track.ground
        fill = _rgb(GROUND_FILL)
        for i in range(len(ground) - 1):
            (x0, y0), (x1, y1) = ground[i], ground[i + 1]
            if x1 < scroll or x0 > scroll + view_w:
                continue
            pg.draw.polygon(surf, fill, [px(x0, y0), px(x1, y1), px(x1, 0.0), px(x0, 0.0)])
            pg.draw.line(surf, _rgb(track.ground_colors[i]), px(x0, y0), px(x1, y1), 2)

        # start flag
        fx = TERRAIN_STEP * 3
        if scroll <= fx <= scroll + view_w:
            y1, y2 = TERRAIN_HEIGHT, TERRAIN_HEIGHT + 50 / SCALE
            pg.draw.line(surf, (0, 0, 0), px(fx, y1), px(fx, y2), 2)
            flag = [px(fx, y2), px(fx, y2 - 10 / SCALE), px(fx + 25 / SCALE, y2 - 5 / SCALE)]
            pg.draw.polygon(surf, (230, 51, 0), flag)
            pg.draw.polygon(surf, (0, 0, 0), flag, 1)

        for ob in track.obstacles:
            v = ob.vertices
            if v[:, 0].max() < scroll or v[:, 0].min() > scroll + view_w:
                continue
            pts = [px(x, y) for x, y in v.tolist()]
            pg.draw.polygon(surf, _rgb(ob.fill), pts)
            pg.draw.polygon(surf, _rgb(ob.outline), pts, 2)

        if lidar_origin is not None and lidar_offsets is not None and lidar_fractions is not None:
            ox, oy = lidar_origin
            for (dx, dy), f in zip(lidar_offsets, lidar_fractions):
                pg.draw.line(surf, _rgb(_LIDAR), px(ox, oy), px(ox + f * dx, oy + f * dy), 1)

        walkers = [(morphology, poses)] if morphology is not None and poses is not None else []
        for morph, body_poses in [*walkers, *more_walkers]:
            for spec, (x, y, a) in zip(morph.bodies, np.asarray(body_poses).tolist()):
                c, s = math.cos(a), math.sin(a)
                pts = [px(x + c * vx - s * vy, y + s * vx + c * vy) for vx, vy in spec.vertices.tolist()]
                pg.draw.polygon(surf, _rgb(spec.fill), pts)
                pg.draw.polygon(surf, _rgb(spec.outline), pts, 2)

        if self.human:
            pg.event.pump()
            self._screen.blit(surf, (0, 0))
            pg.display.flip()
            self._clock.tick(self.fps)
            return None
        return np.ascontiguousarray(np.transpose(pg.surfarray.array3d(surf), (1, 0, 2)))

    def close(self) -> None:
        """Close the window (if any)."""
        if self._screen is not None:
            self._pg.display.quit()
            self._screen = None
