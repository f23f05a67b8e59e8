"""One-dimensional lookup tables (characteristic curves from parameter files)."""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass


@dataclass
class Curve:
    """Piecewise-linear y(x) through increasing x; the end values are held outside."""

    x: list[float]
    y: list[float]

    @classmethod
    def from_pairs(cls, pairs: list[list[float]], sx: float = 1.0, sy: float = 1.0) -> Curve:
        """From ``[[x, y], ...]``, scaling x by sx and y by sy (unit conversion)."""
        return cls([p[0] * sx for p in pairs], [p[1] * sy for p in pairs])

    def __call__(self, x: float) -> float:
        xs, ys = self.x, self.y
        if x <= xs[0]:
            return ys[0]
        if x >= xs[-1]:
            return ys[-1]
        i = bisect_right(xs, x) - 1
        return ys[i] + (ys[i + 1] - ys[i]) * (x - xs[i]) / (xs[i + 1] - xs[i])

    def with_slope(self, x: float) -> tuple[float, float]:
        """y(x) and dy/dx (0 where the end values are held)."""
        xs, ys = self.x, self.y
        if x <= xs[0]:
            return ys[0], 0.0
        if x >= xs[-1]:
            return ys[-1], 0.0
        i = bisect_right(xs, x) - 1
        slope = (ys[i + 1] - ys[i]) / (xs[i + 1] - xs[i])
        return ys[i] + slope * (x - xs[i]), slope
