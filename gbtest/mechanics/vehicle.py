"""Vehicle on the wheel shaft: translational mass as inertia m·r², aerodynamic drag, grade and
rolling resistance.

    J_vehicle  = m * r² + J_wheels                                   (added to the wheel shaft)
    T_aero     = -0.5 * rho_air * c_w * A_f * v|v| * r,   v = w * r
    T_grade    = -m * g * sin(atan(grade)) * r                        (grade: rise/run, input)
    rolling    = a brake on the wheel shaft, mu = f_r, cgeo = r, fn = m·g·cos(atan(grade))

Rolling resistance is a friction element so that a vehicle at rest stays at rest until the
drive torque exceeds it, instead of being pushed backwards by a sign function.

With ``driven_wheels``, the shaft is the body (the car as inertia m·r² at the tyre radius) and
the driven axle's tyres join it to the driven wheels' shaft (``gbtest.mechanics.tyre``): the
wheels can spin or lock. Without, the wheels roll on the road without slip.

The engine controller's vehicle speed limit and traction control are the vehicle's
(``speed_limit_kmh``, ``traction_slip_mps``): the engine reads the body's and the driven
wheels' speeds for them (``gbtest.mechanics.engine``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from gbtest.equations import equation
from gbtest.mechanics.friction import HOUSING, FrictionElement, MuTable
from gbtest.mechanics.network import Vector
from gbtest.mechanics.registry import BuildContext, Element, ElementType, register
from gbtest.mechanics.tyre import driven_tyres
from gbtest.schema import Checked, Field, fail
from gbtest.signals import Signal
from gbtest.units import G

# What the road/friction input may be: ice (0.1) to a dry high-grip surface (1.2), over dry
# asphalt's 1.0.
ROAD_FRICTION = (0.05, 1.2)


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
    return road_load_at(w, math.sin(math.atan(grade)), mass, radius, cw_area, rho_air)


@equation
def road_load_at(
    w: float, sin_grade: float, mass: float, radius: float, cw_area: float, rho_air: float
) -> float:
    """road_load_torque with the grade's angle as its sine, sin(atan(grade)): a fixed-step
    model takes it once per grade, not once per step."""
    v = w * radius
    f_aero = 0.5 * rho_air * cw_area * v * abs(v)
    f_grade = mass * G * sin_grade
    return -(f_aero + f_grade) * radius


@equation
def road_load_slope(w: float, radius: float, cw_area: float, rho_air: float) -> float:
    """d(road_load_torque)/dw, N·m·s/rad: the aerodynamic drag's (the grade's is constant)."""
    return float(-rho_air * cw_area * abs(w) * radius**3.0)  # a float power: pow, compiled too


@dataclass
class RoadLoad:
    name: str
    shaft: int
    mass: float  # kg
    radius: float  # m, dynamic tyre radius
    cw_area: float  # m², c_w * A_f
    rho_air: float  # kg/m³
    grade: Signal  # rise/run
    speed_limit_kmh: float = math.inf  # the engine controller's, on the road speed
    speed_band_kmh: float = 2.0  # below the limit, the torque falls to drag over this band
    traction_slip_mps: float = math.inf  # traction control: the most driven-wheel slip, m/s
    traction_band_mps: float = 0.5  # below it, the torque falls to drag over this band

    def add_torques(self, t: float, w: Vector, phi: Vector, F: Vector) -> float:
        ws = float(w[self.shaft])
        tau = road_load_torque(
            ws, self.grade.value(t), self.mass, self.radius, self.cw_area, self.rho_air
        )
        F[self.shaft] += tau
        return tau * ws

    def add_jacobian(self, t: float, w: Vector, phi: Vector, dFdw: Vector, dFdphi: Vector) -> None:
        ws = float(w[self.shaft])
        dFdw[self.shaft, self.shaft] += road_load_slope(ws, self.radius, self.cw_area, self.rho_air)


def _build(spec: Checked, ctx: BuildContext) -> list[Element]:
    shaft = ctx.shaft(spec["shaft"])
    m, r = spec["mass"], spec["radius"]
    ctx.add_inertia(shaft, m * r * r + spec["J_wheels"])
    grade = spec["grade"]
    road = RoadLoad(
        spec["name"], shaft, m, r, spec["c_w"] * spec["A_f"], spec["rho_air"], grade,
        spec["speed_limit_kmh"], spec["speed_limit_band_kmh"], spec["traction_slip_mps"],
        spec["traction_band_mps"],
    )  # fmt: skip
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
    if spec["driven_wheels"] is None:
        return [road, rolling]
    return [road, rolling, _tyres(spec, ctx, shaft)]


def _tyres(spec: Checked, ctx: BuildContext, body: int) -> FrictionElement:
    label = f"vehicle {spec['name']!r}"
    wheels = ctx.shaft(spec["driven_wheels"])
    if wheels == body:
        raise fail(ctx.file, f"{label}.driven_wheels", "expected a shaft other than the body")
    transfer = spec["cg_height"] / spec["wheelbase"]
    pts = spec["tyre_mu"]
    mu = MuTable([p[0] for p in pts], [p[1] for p in pts])
    if min(mu.mu) <= 0.0 or (len(pts) > 1 and mu.slope(mu.w[-1]) < 0.0):
        raise fail(
            ctx.file, f"{label}.tyre_mu",
            "expected coefficients > 0 that end level or rising (the table extrapolates "
            "linearly: a falling end would reach 0 on a spinning wheel)",
        )  # fmt: skip
    # the load transfer must leave the axle a normal force at the highest grip: mu_eff finite
    grip = spec["tyre_peak"] * max(mu.mu) * ROAD_FRICTION[1]
    if transfer * grip >= 0.9:
        raise fail(
            ctx.file, f"{label}.cg_height",
            f"expected cg_height / wheelbase x the highest grip ({grip:.3g}) below 0.9",
        )  # fmt: skip
    return driven_tyres(
        f"{spec['name']}.tyres", body, wheels, spec["mass"], spec["radius"],
        spec["axle_share"], transfer, mu, spec["tyre_peak"], spec["grade"],
        spec["road_friction"],
    )  # fmt: skip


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
            "driven_wheels": Field(
                "shaft", False, None, "the driven axle's wheels: tyres between them and the body"
            ),
            "axle_share": Field("fraction", False, 0.5, "static weight on the driven axle"),
            "cg_height": Field("nonneg", False, 0.0, "centre of gravity over the road, m"),
            "wheelbase": Field("positive", False, 2.8, "m"),
            "tyre_mu": Field(
                "table", False, [[0.0, 1.0]], "[[slip rad/s, mu], ...] on dry asphalt"
            ),
            "tyre_peak": Field("number", False, 1.0, "static over sliding grip at zero slip"),
            "road_friction": Field(
                "signal",
                False,
                {"type": "input", "name": "road/friction", "default": 1.0},
                "the road's grip over dry asphalt's (wet about 0.5)",
            ),
            "speed_limit_kmh": Field(
                "positive", False, math.inf, "the engine controller's speed limit, km/h"
            ),
            "speed_limit_band_kmh": Field(
                "positive", False, 2.0, "the torque falls to drag over this band, km/h"
            ),
            "traction_slip_mps": Field(
                "positive",
                False,
                math.inf,
                "traction control: the driven wheels' most slip over the road, m/s",
            ),
            "traction_band_mps": Field(
                "positive", False, 0.5, "the torque falls to drag over this band, m/s"
            ),
            "estimate": Field("bool", False, False, "some values are engineering estimates"),
            "source": Field("str", False, None, "where the values come from"),
        },
        _build,
        "vehicle mass, aerodynamic drag, grade and rolling resistance on the wheel shaft",
    ),
)
