"""Vehicle on the wheel shaft: translational mass as inertia m·r², aerodynamic drag, grade and
rolling resistance.

    J_vehicle  = m * r² + J_wheels                                   (added to the wheel shaft)
    T_aero     = -0.5 * rho_air * c_w * A_f * v|v| * r,   v = w * r
    T_grade    = -m * g * sin(atan(grade)) * r                        (grade: rise/run, input)
    rolling    = a brake on the wheel shaft, mu = f_r, cgeo = r, fn = m·g·cos(atan(grade))

Rolling resistance is a friction element so that a vehicle at rest stays at rest until the
drive torque exceeds it, instead of being pushed backwards by a sign function.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from gbtest.equations import equation
from gbtest.mechanics.friction import HOUSING, FrictionElement, MuTable
from gbtest.mechanics.network import Vector
from gbtest.mechanics.registry import BuildContext, Element, ElementType, register
from gbtest.schema import Checked, Field
from gbtest.signals import Signal
from gbtest.units import G


@dataclass
class CosGrade(Signal):
    grade: Signal

    def value(self, t: float) -> float:
        return math.cos(math.atan(self.grade.value(t)))

    def discontinuities(self, t0: float, t1: float) -> list[float]:
        return self.grade.discontinuities(t0, t1)


@equation
def road_load_torque(
    w: float, grade: float, mass: float, radius: float, cw_area: float, rho_air: float
) -> float:
    """Torque (N·m) of aerodynamic drag and grade on the wheel shaft turning at w (rad/s)."""
    v = w * radius
    f_aero = 0.5 * rho_air * cw_area * v * abs(v)
    f_grade = mass * G * math.sin(math.atan(grade))
    return -(f_aero + f_grade) * radius


@dataclass
class RoadLoad:
    name: str
    shaft: int
    mass: float  # kg
    radius: float  # m, dynamic tyre radius
    cw_area: float  # m², c_w * A_f
    rho_air: float  # kg/m³
    grade: Signal  # rise/run

    def add_torques(self, t: float, w: Vector, phi: Vector, F: Vector) -> float:
        ws = float(w[self.shaft])
        tau = road_load_torque(
            ws, self.grade.value(t), self.mass, self.radius, self.cw_area, self.rho_air
        )
        F[self.shaft] += tau
        return tau * ws

    def add_jacobian(self, t: float, w: Vector, phi: Vector, dFdw: Vector, dFdphi: Vector) -> None:
        ws = float(w[self.shaft])
        r = self.radius
        dFdw[self.shaft, self.shaft] -= self.rho_air * self.cw_area * abs(ws) * r**3


def overrides(fields: Mapping[str, float] | None) -> dict[str, Mapping[str, float]] | None:
    """A scenario's [vehicle] values as ``load_network`` overrides of the network's vehicle."""
    return {"vehicle": fields} if fields else None


def _build(spec: Checked, ctx: BuildContext) -> list[Element]:
    shaft = ctx.shaft(spec["shaft"])
    m, r = spec["mass"], spec["radius"]
    ctx.add_inertia(shaft, m * r * r + spec["J_wheels"])
    grade = spec["grade"]
    road = RoadLoad(spec["name"], shaft, m, r, spec["c_w"] * spec["A_f"], spec["rho_air"], grade)
    rolling = FrictionElement(
        f"{spec['name']}.rolling",
        "brake",
        HOUSING,
        shaft,
        fn_max=m * G,
        cgeo=r,
        peak=1.0,
        mu_pos=MuTable([0.0], [spec["f_r"]]),
        f_normalized=CosGrade(grade),
    )
    return [road, rolling]


register(
    "vehicle",
    ElementType(
        {
            "name": Field("name"),
            "shaft": Field("shaft"),
            "mass": Field("positive", doc="vehicle mass incl. driver, kg"),
            "radius": Field("positive", doc="dynamic tyre radius, m"),
            "J_wheels": Field("nonneg", False, 0.0, "all wheels and tyres, kg·m²"),
            "c_w": Field("nonneg", doc="drag coefficient"),
            "A_f": Field("nonneg", doc="frontal area, m²"),
            "rho_air": Field("positive", False, 1.2, "air density, kg/m³"),
            "f_r": Field("nonneg", doc="rolling-resistance coefficient"),
            "grade": Field("signal", False, {"type": "input", "name": "road/grade"}, "rise/run"),
            "estimate": Field("bool", False, False, "some values are engineering estimates"),
            "source": Field("str", False, None, "where the values come from"),
        },
        _build,
        "vehicle mass, aerodynamic drag, grade and rolling resistance on the wheel shaft",
    ),
)
