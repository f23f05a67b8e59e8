"""Oil properties and the orifice law, each with its derivative (for the analytic Jacobian).

Effective bulk modulus with entrained air (Simscape/MapleSim form, docs/hydraulics.md §1.1),
p gauge, p_a = 101325 Pa, n the polytropic index:

    E(p) = E_l · (1 + α·(p_a/(p_a+p))^(1/n)) / (1 + α·p_a^(1/n) / (n·(p_a+p)^((n+1)/n)) · E_l)

Turbulent orifice with laminar regularisation (Modelica regRoot, docs/hydraulics.md §1.3):

    q = Cd·A·sqrt(2/ρ) · Δp / (Δp² + p_l²)^(1/4)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from gbtest.equations import equation

P_ATM = 101325.0  # Pa


@equation
def orifice_flow(k: float, pl2: float, dp: float) -> tuple[float, float]:
    """Flow q = k·dp/(dp² + p_l²)^(1/4) (m³/s) and dq/d(dp), with k = Cd·A·sqrt(2/ρ) and
    pl2 = p_l² (Pa²) the laminar regularisation."""
    r = dp * dp + pl2
    root = math.sqrt(math.sqrt(r))
    return k * dp / root, k * (0.5 * dp * dp + pl2) / (root * r)


@dataclass(frozen=True)
class Oil:
    density: float  # kg/m³
    bulk_modulus: float  # Pa, pure oil E_l
    air_fraction: float  # α at 1 atm
    polytropic_index: float  # n
    p_laminar: float  # Pa, regularisation of the orifice law
    discharge_coefficient: float  # Cd

    def E(self, p: float) -> tuple[float, float]:
        """Effective bulk modulus E(p) (Pa) and dE/dp; constant below 0 Pa gauge."""
        a, n, El = self.air_fraction, self.polytropic_index, self.bulk_modulus
        neg = p < 0.0
        pg = 0.0 if neg else p
        s = P_ATM + pg
        u = P_ATM / s
        num = 1.0 + a * u ** (1.0 / n)
        c = a * P_ATM ** (1.0 / n) / n * El
        den = 1.0 + c * s ** (-(n + 1.0) / n)
        E = El * num / den
        if neg:
            return E, 0.0
        dnum = a / n * u ** (1.0 / n - 1.0) * (-P_ATM / (s * s))
        dden = c * (-(n + 1.0) / n) * s ** (-(n + 1.0) / n - 1.0)
        return E, El * (dnum * den - num * dden) / (den * den)

    def orifice(self, area: float, dp: float) -> tuple[float, float]:
        """Flow (m³/s) through an orifice of area (m²) at pressure drop dp (Pa), and dq/d(dp)."""
        k = self.discharge_coefficient * area * math.sqrt(2.0 / self.density)
        return orifice_flow(k, self.p_laminar * self.p_laminar, dp)

    def compliance_integral(self, p0: float, p1: float) -> float:
        """∫ dp / E(p) from p0 to p1 (a fixed volume's stored oil per m³), by Gauss-Legendre."""
        nodes = (-0.9061798459, -0.5384693101, 0.0, 0.5384693101, 0.9061798459)
        weights = (0.2369268851, 0.4786286705, 0.5688888889, 0.4786286705, 0.2369268851)
        total = 0.0
        steps = 64
        h = (p1 - p0) / steps
        for k in range(steps):
            mid = p0 + (k + 0.5) * h
            for x, w in zip(nodes, weights, strict=True):
                total += w * 0.5 * h / self.E(mid + 0.5 * h * x)[0]
        return total


def area_of(diameter: float) -> float:
    return math.pi * diameter * diameter / 4.0
