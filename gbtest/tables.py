"""One-dimensional lookup tables (characteristic curves from parameter files)."""

from __future__ import annotations

from dataclasses import dataclass

from gbtest.equations import interp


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
        return interp(self.x, self.y, len(self.x), x)[0]

    def with_slope(self, x: float) -> tuple[float, float]:
        """y(x) and dy/dx (0 where the end values are held)."""
        return interp(self.x, self.y, len(self.x), x)
