"""Drawing the arena into an RGB array with numpy alone (no plotting library needed)."""

from __future__ import annotations

import numpy as np

from ._pyshield import Scenario

#: An RGB colour, each channel in ``0..=255``.
Colour = tuple[int, int, int]

BACKGROUND = (250, 250, 247)
OUTSIDE = (214, 214, 210)
GOAL = (120, 200, 120)
AGENT = (200, 40, 40)
TRAIL = (230, 120, 110)
REGION_COLOURS = [(70, 130, 200), (230, 160, 40), (150, 90, 190), (40, 170, 170), (120, 120, 120)]


class Canvas:
    """An image of ``size x size`` pixels showing the world with a margin around it."""

    def __init__(self, scenario: Scenario, size: int = 512, also: np.ndarray | None = None) -> None:
        (x0, y0), (x1, y1) = scenario.world
        # The view covers the world and every point of `also` (an agent may leave the world).
        lo_x, lo_y, hi_x, hi_y = x0, y0, x1, y1
        if also is not None and len(also):
            lo_x, lo_y = min(lo_x, float(also[:, 0].min())), min(lo_y, float(also[:, 1].min()))
            hi_x, hi_y = max(hi_x, float(also[:, 0].max())), max(hi_y, float(also[:, 1].max()))
        span = max(hi_x - lo_x, hi_y - lo_y)
        pad = 0.05 * span
        self.origin = (lo_x - pad, lo_y - pad)
        self.scale = size / (span + 2 * pad)
        self.size = size
        self.image = np.empty((size, size, 3), dtype=np.uint8)
        self.image[:] = OUTSIDE
        ax, ay = self.pixel(x0, y1)
        bx, by = self.pixel(x1, y0)
        self.image[max(ay, 0) : max(by, 0), max(ax, 0) : max(bx, 0)] = BACKGROUND

    def pixel(self, x: float, y: float) -> tuple[int, int]:
        """Column and row of a point (y grows upwards in the world, downwards in the image)."""
        col = int(round((x - self.origin[0]) * self.scale))
        row = int(round(self.size - (y - self.origin[1]) * self.scale))
        return col, row

    def disc(
        self, centre: tuple[float, float], radius: float, colour: Colour, alpha: float = 1.0
    ) -> None:
        """Fills a disc (radius in metres, at least one pixel), blended with ``alpha``."""
        cx = (centre[0] - self.origin[0]) * self.scale
        cy = self.size - (centre[1] - self.origin[1]) * self.scale
        r = max(radius * self.scale, 1.0)
        c0, c1 = int(max(cx - r, 0)), int(min(cx + r + 1, self.size))
        r0, r1 = int(max(cy - r, 0)), int(min(cy + r + 1, self.size))
        if c0 >= c1 or r0 >= r1:
            return
        cols = np.arange(c0, c1) + 0.5
        rows = np.arange(r0, r1) + 0.5
        mask = (cols[None, :] - cx) ** 2 + (rows[:, None] - cy) ** 2 <= r * r
        patch = self.image[r0:r1, c0:c1]
        blended = (1 - alpha) * patch[mask] + alpha * np.asarray(colour, dtype=np.float64)
        patch[mask] = blended.astype(np.uint8)

    def box(
        self, centre: tuple[float, float], half: tuple[float, float], colour: Colour, alpha: float
    ) -> None:
        """Fills an axis-aligned box given by its half extents."""
        ax, ay = self.pixel(centre[0] - half[0], centre[1] + half[1])
        bx, by = self.pixel(centre[0] + half[0], centre[1] - half[1])
        ax, ay = max(ax, 0), max(ay, 0)
        bx, by = min(bx, self.size), min(by, self.size)
        if ax < bx and ay < by:
            patch = self.image[ay:by, ax:bx]
            patch[:] = ((1 - alpha) * patch + alpha * np.asarray(colour)).astype(np.uint8)

    def polyline(self, points: np.ndarray, colour: Colour, width: float) -> None:
        """Draws a path as a chain of small discs spaced a pixel apart."""
        if len(points) == 0:
            return
        step = 1.0 / self.scale
        pieces = [points[:1]]
        for a, b in zip(points[:-1], points[1:]):
            n = int(np.ceil(np.linalg.norm(b - a) / step))
            if n > 0:
                s = np.linspace(0.0, 1.0, n + 1)[1:, None]
                pieces.append(a + s * (b - a))
        for p in np.concatenate(pieces):
            self.disc((float(p[0]), float(p[1])), width / self.scale, colour)


def draw(
    scenario: Scenario,
    centres: np.ndarray,
    trail: np.ndarray,
    size: int = 512,
) -> np.ndarray:
    """The arena: the world, the goal, each target region at ``centres``, the agent's
    ``trail`` (positions so far) and the agent. Returns ``(size, size, 3)`` ``uint8``."""
    trail = np.asarray(trail, dtype=np.float64).reshape(-1, 2)
    canvas = Canvas(scenario, size, also=trail)
    goal, goal_r = scenario.goal
    canvas.disc(goal, goal_r, GOAL, alpha=0.6)
    for k, (target, c) in enumerate(zip(scenario.targets, centres)):
        colour = REGION_COLOURS[k % len(REGION_COLOURS)]
        centre = (float(c[0]), float(c[1]))
        if "radius" in target:
            canvas.disc(centre, float(target["radius"]), colour, alpha=0.55)
        else:
            canvas.box(centre, tuple(target["half"]), colour, alpha=0.55)
    canvas.polyline(trail, TRAIL, width=1.0)
    if len(trail):
        last = trail[-1]
        canvas.disc((float(last[0]), float(last[1])), 0.12, AGENT)
    return canvas.image
