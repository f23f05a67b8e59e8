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
from functools import cached_property

from gbtest.equations import equation
from gbtest.hydraulics.viscosity import Viscosity

P_ATM = 101325.0  # Pa


@equation
def orifice_flow(k: float, pl2: float, dp: float) -> tuple[float, float]:
    """Flow q = k·dp/(dp² + p_l²)^(1/4) (m³/s) and dq/d(dp), with k = Cd·A·sqrt(2/ρ) and
    pl2 = p_l² (Pa²) the laminar regularisation."""
    r = dp * dp + pl2
    root = math.sqrt(math.sqrt(r))
    return k * dp / root, k * (0.5 * dp * dp + pl2) / (root * r)


@equation
def bulk_modulus(p: float, air: float, n: float, e_oil: float) -> tuple[float, float]:
    """Effective bulk modulus E(p) (Pa) of oil with entrained air at gauge pressure p (Pa),
    and dE/dp: the pure oil's e_oil, the air's fraction at 1 atm and its polytropic index n;
    constant below 0 Pa gauge."""
    neg = p < 0.0
    pg = 0.0 if neg else p
    s = P_ATM + pg
    u = P_ATM / s
    num = 1.0 + air * u ** (1.0 / n)
    c = air * P_ATM ** (1.0 / n) / n * e_oil
    den = 1.0 + c * s ** (-(n + 1.0) / n)
    E = e_oil * num / den
    if neg:
        return E, 0.0
    dnum = air / n * u ** (1.0 / n - 1.0) * (-P_ATM / (s * s))
    dden = c * (-(n + 1.0) / n) * s ** (-(n + 1.0) / n - 1.0)
    return E, e_oil * (dnum * den - num * dden) / (den * den)


@equation
def passage_flow(k: float, pl2: float, r_lam: float, dp: float) -> tuple[float, float]:
    """Flow (m³/s) and dq/d(dp) through an orifice (coefficient k, as orifice_flow) in series
    with a laminar passage of resistance r_lam (Pa·s/m³): dp = r_lam·q + |q|·q/k² with the
    orifice's regularisation, solved for q without cancellation,

        q = 2·dp / (r_lam + sqrt(r_lam² + 4·sqrt(dp² + p_l²)/k²)),

    which is orifice_flow itself when r_lam = 0."""
    ik2 = 1.0 / (k * k)
    sr = math.sqrt(dp * dp + pl2)
    s = math.sqrt(r_lam * r_lam + 4.0 * sr * ik2)
    inv_d = 1.0 / (r_lam + s)
    q = 2.0 * dp * inv_d
    # dq/d(dp) = 2/d − q/d · ds/d(dp), ds/d(dp) = 2·dp/(k²·s·sqrt(dp² + p_l²))
    return q, inv_d * (2.0 - q * 2.0 * dp * ik2 / (s * sr))


def laminar_resistance(density: float, nu: float, length: float, diameter: float) -> float:
    """Hagen-Poiseuille, Pa·s/m³: 128·rho·nu·L / (pi·D⁴) (nu in m²/s); 0 without a passage."""
    if length == 0.0:
        return 0.0
    return 128.0 * density * nu * length / (math.pi * diameter**4)


@dataclass(frozen=True)
class Oil:
    density: float  # kg/m³
    bulk_modulus: float  # Pa, pure oil E_l
    air_fraction: float  # α at 1 atm
    polytropic_index: float  # n
    p_laminar: float  # Pa, regularisation of the orifice law
    discharge_coefficient: float  # Cd
    # (°C, mm²/s) twice: Walther's line (gbtest.hydraulics.viscosity); none: one viscosity
    viscosity: tuple[tuple[float, float], tuple[float, float]] | None = None
    reference_c: float = 80.0  # °C at which the circuit's leakages, passages and drags hold

    @cached_property
    def walther(self) -> Viscosity | None:
        if self.viscosity is None:
            return None
        return Viscosity(self.viscosity, self.reference_c)

    def viscosity_ratio(self, temp_c: float) -> float:
        """nu(temp_c) / nu(reference_c); 1 for an oil without a viscosity curve."""
        w = self.walther
        return 1.0 if w is None else w.ratio(temp_c)

    def nu(self, temp_c: float) -> float:
        """Kinematic viscosity, m²/s (NaN without a curve)."""
        w = self.walther
        return math.nan if w is None else w.nu(temp_c) * 1e-6

    def E(self, p: float) -> tuple[float, float]:
        """Effective bulk modulus E(p) (Pa) and dE/dp; constant below 0 Pa gauge."""
        return bulk_modulus(p, self.air_fraction, self.polytropic_index, self.bulk_modulus)

    def orifice(self, area: float, dp: float) -> tuple[float, float]:
        """Flow (m³/s) through an orifice of area (m²) at pressure drop dp (Pa), and dq/d(dp)."""
        k = self.discharge_coefficient * area * math.sqrt(2.0 / self.density)
        return orifice_flow(k, self.p_laminar * self.p_laminar, dp)

    def passage(self, area: float, r_lam: float, dp: float) -> tuple[float, float]:
        """An orifice of this area in series with a laminar passage of resistance r_lam."""
        k = self.discharge_coefficient * area * math.sqrt(2.0 / self.density)
        return passage_flow(k, self.p_laminar * self.p_laminar, r_lam, dp)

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
