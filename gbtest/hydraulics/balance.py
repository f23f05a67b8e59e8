"""Oil volume balance of an acausal run: what the pump delivered went to the sump or is stored.

    V_pump = V_sump + Σ_nodes ∫ V/E(p) dp + Σ_cylinders A·Δx

The pump and sump volumes are integrated by the solver alongside the model; the stored
volume is evaluated afterwards from the recorded pressures and piston positions, so the
balance checks that every internal flow leaves one node and enters another.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gbtest.hydraulics.circuit import Circuit
from gbtest.hydraulics.oil import Oil

Trace = dict[str, np.ndarray]


def compliance_table(oil: Oil, p_max: float = 40e5, n: int = 801) -> tuple[np.ndarray, np.ndarray]:
    """Φ(p) = ∫_0^p dp/E(p) on a grid (1/E is constant below 0 Pa)."""
    ps = np.linspace(0.0, p_max, n)
    phi = np.zeros(n)
    for i in range(1, n):
        phi[i] = phi[i - 1] + oil.compliance_integral(ps[i - 1], ps[i])
    return ps, phi


def _phi(p: np.ndarray, ps: np.ndarray, phis: np.ndarray, e0: float) -> np.ndarray:
    out = np.interp(p, ps, phis)
    return np.asarray(np.where(p < 0.0, p / e0, out), dtype=float)


@dataclass
class VolumeBalance:
    pumped: float  # m³
    to_sump: float  # m³
    stored_compression: float  # m³
    stored_pistons: float  # m³

    @property
    def residual(self) -> float:
        return self.pumped - self.to_sump - self.stored_compression - self.stored_pistons

    @property
    def relative(self) -> float:
        return abs(self.residual) / self.pumped


def volume_balance(trace: Trace, circuit: Circuit) -> VolumeBalance:
    oil = circuit.oil
    ps, phis = compliance_table(oil)
    e0 = oil.E(0.0)[0]
    stored = 0.0
    for node, fixed in circuit.volumes.items():
        p = trace[f"p/{node}"]
        stored += fixed * float(_phi(p[-1:], ps, phis, e0)[0] - _phi(p[:1], ps, phis, e0)[0])
    pistons = 0.0
    for cyl in circuit.cylinders:
        p, x = trace[f"p/{cyl.name}"], trace[f"x/{cyl.name}"]
        vol = cyl.dead_volume + cyl.area * x
        dphi = np.diff(_phi(p, ps, phis, e0))
        stored += float(np.sum(0.5 * (vol[1:] + vol[:-1]) * dphi))
        pistons += cyl.area * float(x[-1] - x[0])
    return VolumeBalance(
        float(trace["V/pump"][-1] - trace["V/pump"][0]),
        float(trace["V/tank"][-1] - trace["V/tank"][0]),
        stored,
        pistons,
    )
