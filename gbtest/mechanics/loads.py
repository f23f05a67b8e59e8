"""Elementary torque components of the rotational network (MSL ``Rotational.Sources`` and
``Components.SpringDamper``)."""

from __future__ import annotations

from dataclasses import dataclass

from gbtest.equations import equation
from gbtest.mechanics.friction import HOUSING
from gbtest.mechanics.network import Vector
from gbtest.signals import Signal


@dataclass
class TorqueSource:
    """``tau(t)`` (N·m) accelerating shaft ``shaft`` (MSL ``Sources.Torque``)."""

    name: str
    shaft: int
    tau: Signal

    def add_torques(self, t: float, w: Vector, phi: Vector, F: Vector) -> float:
        tau = self.tau.value(t)
        F[self.shaft] += tau
        return float(tau * w[self.shaft])

    def add_jacobian(self, t: float, w: Vector, phi: Vector, dFdw: Vector, dFdphi: Vector) -> None:
        return None


@equation
def quadratic_torque(
    w: float, tau_nominal: float, w_nominal: float, both: bool
) -> tuple[float, float]:
    """tau_nominal·(w/w_nominal)² (N·m; with ``both`` its sign follows w) and its slope by w."""
    r = w / w_nominal
    tau = tau_nominal * (r * abs(r) if both else r * r)
    return tau, 2.0 * tau_nominal * (abs(r) if both else r) / w_nominal


@dataclass
class QuadraticSpeedTorque:
    """``tau = tau_nominal * (w / w_nominal)^2`` on the shaft, N·m
    (MSL ``QuadraticSpeedDependentTorque``; with ``both_directions`` the sign follows w)."""

    name: str
    shaft: int
    tau_nominal: float  # N·m
    w_nominal: float  # rad/s
    both_directions: bool = False

    def add_torques(self, t: float, w: Vector, phi: Vector, F: Vector) -> float:
        ws = float(w[self.shaft])
        tau = quadratic_torque(ws, self.tau_nominal, self.w_nominal, self.both_directions)[0]
        F[self.shaft] += tau
        return tau * ws

    def add_jacobian(self, t: float, w: Vector, phi: Vector, dFdw: Vector, dFdphi: Vector) -> None:
        ws = float(w[self.shaft])
        slope = quadratic_torque(ws, self.tau_nominal, self.w_nominal, self.both_directions)[1]
        dFdw[self.shaft, self.shaft] += slope


@equation
def drag_torque(w: float, d1: float, d2: float) -> tuple[float, float]:
    """Speed-dependent drag on a shaft turning at w (rad/s): −(d1·w + d2·w·|w|) (N·m), and
    its derivative by w. d1 N·m·s/rad (seals, bearings), d2 N·m·s²/rad² (oil churning)."""
    return -(d1 * w + d2 * w * abs(w)), -(d1 + 2.0 * d2 * abs(w))


@dataclass
class Drag:
    """Bearing, seal and churning drag of a shaft against the housing (the spin losses of a
    gearbox or axle: they take power whatever the load, docs/mechanics.md §4.3)."""

    name: str
    shaft: int
    d1: float  # N·m·s/rad
    d2: float  # N·m·s²/rad²

    def add_torques(self, t: float, w: Vector, phi: Vector, F: Vector) -> float:
        ws = float(w[self.shaft])
        tau = drag_torque(ws, self.d1, self.d2)[0]
        F[self.shaft] += tau
        return tau * ws

    def add_jacobian(self, t: float, w: Vector, phi: Vector, dFdw: Vector, dFdphi: Vector) -> None:
        dFdw[self.shaft, self.shaft] += drag_torque(float(w[self.shaft]), self.d1, self.d2)[1]


@equation
def spring_damper_torque(
    phi_rel: float, w_rel: float, c: float, d: float, phi_rel0: float
) -> float:
    """tau = c·(phi_rel − phi_rel0) + d·w_rel (N·m), acting +tau on flange a, −tau on b."""
    return c * (phi_rel - phi_rel0) + d * w_rel


@dataclass
class SpringDamper:
    """Torsional spring c (N·m/rad) and damper d (N·m·s/rad) between shafts a and b
    (MSL ``SpringDamper``): ``tau = c*(phi_b - phi_a - phi_rel0) + d*(w_b - w_a)``."""

    name: str
    a: int
    b: int
    c: float
    d: float
    phi_rel0: float = 0.0

    def _rel(self, x: Vector) -> float:
        xa = x[self.a] if self.a != HOUSING else 0.0
        return float(x[self.b] - xa)

    def add_torques(self, t: float, w: Vector, phi: Vector, F: Vector) -> float:
        w_rel = self._rel(w)
        tau = spring_damper_torque(self._rel(phi), w_rel, self.c, self.d, self.phi_rel0)
        if self.a != HOUSING:
            F[self.a] += tau
        F[self.b] -= tau
        return -tau * w_rel

    def add_jacobian(self, t: float, w: Vector, phi: Vector, dFdw: Vector, dFdphi: Vector) -> None:
        # tau depends on (x_b - x_a); it acts +tau on a and -tau on b.
        for x_row, coef in ((dFdphi, self.c), (dFdw, self.d)):
            for i, s_row in ((self.a, 1.0), (self.b, -1.0)):
                if i == HOUSING:
                    continue
                x_row[i, self.b] += s_row * coef
                if self.a != HOUSING:
                    x_row[i, self.a] -= s_row * coef

    def potential_energy(self, phi: Vector) -> float:
        """Energy stored in the spring, J."""
        x = self._rel(phi) - self.phi_rel0
        return 0.5 * self.c * x * x
