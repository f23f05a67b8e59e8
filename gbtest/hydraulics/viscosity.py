"""The oil's kinematic viscosity over temperature: Walther's equation (ASTM D341),

    log10(log10(nu + 0.7)) = A − B·log10(T),      nu in mm²/s, T in K,

through two measured points (the ATF's data sheet: 34.5 mm²/s at 40 °C, 7.4 mm²/s at
100 °C, docs/hydraulics.md §1.1). Below 0 °C the line is an extrapolation [E]: it gives
889 mm²/s at −20 °C, the order of a Brookfield reading of such an oil.

What a viscosity changes is said as its ratio to the viscosity at the reference temperature
the circuit's values hold at (``reference_c``): laminar gaps leak and laminar passages pass
in inverse proportion to it, an oil film drags in proportion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

from gbtest.equations import equation

KELVIN = 273.15


@equation
def walther_viscosity(a: float, b: float, temp_c: float) -> float:
    """nu (mm²/s) at temp_c (°C) from Walther's constants A, B."""
    return float(10.0 ** (10.0 ** (a - b * math.log10(temp_c + KELVIN))) - 0.7)


@dataclass(frozen=True)
class Viscosity:
    """Walther's line through two (°C, mm²/s) points; ``reference_c``: where the ratio is 1."""

    points: tuple[tuple[float, float], tuple[float, float]]
    reference_c: float

    @cached_property
    def constants(self) -> tuple[float, float]:
        """Walther's A and B."""
        (t1, n1), (t2, n2) = self.points

        def ll(nu: float) -> float:
            return math.log10(math.log10(nu + 0.7))

        b = (ll(n1) - ll(n2)) / (math.log10(t2 + KELVIN) - math.log10(t1 + KELVIN))
        return ll(n1) + b * math.log10(t1 + KELVIN), b

    def nu(self, temp_c: float) -> float:
        """Kinematic viscosity, mm²/s."""
        a, b = self.constants
        return walther_viscosity(a, b, temp_c)

    @cached_property
    def nu_ref(self) -> float:
        return self.nu(self.reference_c)

    def ratio(self, temp_c: float) -> float:
        """nu(temp_c) / nu(reference_c)."""
        return self.nu(temp_c) / self.nu_ref
