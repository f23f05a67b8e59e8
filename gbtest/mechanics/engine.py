"""Engine: full-load torque curve, closed-throttle drag, pedal map, idle governor and the
controller's torque-reduction request, acting on the crankshaft.

    T_driver  = T_drag(w) + m(pedal) * (T_full(w) - T_drag(w))
    T_idle    = T_drag(w) + clamp(k_idle * (w_idle - w), 0, T_full(w) - T_drag(w))
    T_engine  = min(max(T_driver, T_idle), T_request)          (N·m; 0 below the stall speed)

The engine controller's two limiters cap the driver's torque fraction m(pedal): the fuel cut
at the rev limit, m <= (w_cut − w)/w_band, and the vehicle speed limit, m <= (v_max − v)/v_band
on the road speed of the network's vehicle (its ``speed_limit_kmh``), and traction control,
m <= (s_max − |s|)/s_band on the driven wheels' slip speed s (its ``traction_slip_mps``): the
torque falls to drag across each band, governors without state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from gbtest.equations import Values, equation, interp
from gbtest.mechanics.network import Vector
from gbtest.mechanics.registry import BuildContext, ElementType, register
from gbtest.schema import Checked, Field
from gbtest.signals import Signal
from gbtest.tables import Curve
from gbtest.units import RPM

NO_LIMIT = 1e9  # N·m, the torque limit when the gearbox controller asks for none


@equation
def engine_torque(
    w: float,
    pedal: float,
    limit: float,
    full_x: Values,
    full_y: Values,
    n_full: int,
    drag_x: Values,
    drag_y: Values,
    n_drag: int,
    pedal_x: Values,
    pedal_y: Values,
    n_pedal: int,
    w_stall: float,
    w_idle: float,
    k_idle: float,
    w_cut: float,
    w_band: float,
    cap: float,
) -> tuple[float, float, float]:
    """Engine torque (N·m) at crankshaft speed w (rad/s), pedal 0..1 and the torque limit
    (N·m), and its derivatives by w and by cap. The curves: full load and drag over w, the
    pedal map; the rev limiter (w_cut, w_band, rad/s) and the speed limiter's cap on the
    torque fraction (0..1)."""
    if w < w_stall:
        if w > 0.0:
            tau, d = interp(drag_x, drag_y, n_drag, w)
            return tau, d, 0.0
        return 0.0, 0.0, 0.0
    full, d_full = interp(full_x, full_y, n_full, w)
    drag, d_drag = interp(drag_x, drag_y, n_drag, w)
    span, d_span = full - drag, d_full - d_drag
    m, dm_dw, dm_dcap = interp(pedal_x, pedal_y, n_pedal, pedal)[0], 0.0, 0.0
    rev, d_rev = limiter_fraction(w, w_cut, w_band)
    if rev < m:
        m, dm_dw = rev, d_rev
    if cap < m:
        m, dm_dw, dm_dcap = cap, 0.0, 1.0
    driver, d_driver = drag + m * span, d_drag + m * d_span + dm_dw * span
    gov, d_gov = k_idle * (w_idle - w), -k_idle
    if gov <= 0.0:
        gov, d_gov = 0.0, 0.0
    elif gov >= span:
        gov, d_gov = span, d_span
    idle, d_idle = drag + gov, d_drag + d_gov
    if driver >= idle:
        best, d_best, d_cap = driver, d_driver, dm_dcap * span
    else:
        best, d_best, d_cap = idle, d_idle, 0.0
    if limit < best:
        return (limit, 0.0, 0.0) if limit > drag else (drag, d_drag, 0.0)
    return best, d_best, d_cap


@equation
def limiter_fraction(x: float, limit: float, band: float) -> tuple[float, float]:
    """The torque fraction a limiter allows at x: 1 up to limit − band, falling to 0 at the
    limit, and its derivative by x."""
    f = (limit - x) / band
    if f >= 1.0:
        return 1.0, 0.0
    if f <= 0.0:
        return 0.0, 0.0
    return f, -1.0 / band


@dataclass
class Engine:
    name: str
    shaft: int
    full_load: Curve  # rad/s -> N·m
    drag: Curve  # rad/s -> N·m (negative)
    pedal_map: Curve  # pedal 0..1 -> fraction of the torque range
    w_idle: float  # rad/s
    k_idle: float  # N·m per rad/s below idle
    w_stall: float  # rad/s; no combustion below
    pedal: Signal  # 0..1
    request: Signal  # N·m, the EGS's torque limit
    w_cut: float = math.inf  # rad/s, the rev limiter's fuel cut
    w_band: float = 100.0 * RPM  # rad/s below it where the torque falls to drag
    # the controller's limiters on the road: speed and traction (see link_road)
    road: RoadLimits | None = None
    # the engine controller's driveability filter on the driver's pedal: first-order time
    # constants (s) as the demand rises and as it falls; 0: none. The closed loop's rest-bus
    # engine controller applies it (gbtest.run.io_unit.PedalFilter).
    tip_in_s: float = 0.0
    tip_out_s: float = 0.0

    def torque(self, t: float, w: float) -> float:
        """At crankshaft speed w (rad/s), without the road limiters (which read the road)."""
        return self.torque_at(w, self.pedal.value(t), self.request.value(t))[0]

    def road_cap(self, w: Vector) -> tuple[float, float, float]:
        """The road limiters' cap on the torque fraction, and its derivatives by the body's
        and the driven wheels' speeds."""
        r = self.road
        if r is None:
            return 1.0, 0.0, 0.0
        return self.cap_at(float(w[r.body]), float(w[r.wheels]))

    def cap_at(self, w_body: float, w_wheels: float) -> tuple[float, float, float]:
        """``road_cap`` at these speeds (rad/s) of the body and the driven wheels."""
        r = self.road
        if r is None:
            return 1.0, 0.0, 0.0
        return road_cap(w_body, w_wheels, r.radius, r.v_max, r.v_band, r.slip_max, r.slip_band)

    def torque_and_slopes(self, t: float, w: Vector) -> tuple[float, float, float, float]:
        """Engine torque (N·m) and its derivatives by the crankshaft speed, the body's and
        the driven wheels'."""
        cap, d_body, d_wheels = self.road_cap(w)
        tau, d_w, d_c = self.torque_at(
            float(w[self.shaft]), self.pedal.value(t), self.request.value(t), cap
        )
        return tau, d_w, d_c * d_body, d_c * d_wheels

    def driver_torque(self, w: float, pedal: float) -> float:
        """What the driver asks for (pedal map and idle governor, no torque limit), N·m."""
        return self.torque_at(w, pedal, NO_LIMIT)[0]

    def torque_at(
        self, w: float, pedal: float, limit: float, cap: float = 1.0
    ) -> tuple[float, float, float]:
        f, d, m = self.full_load, self.drag, self.pedal_map
        return engine_torque(
            w, pedal, limit, f.x, f.y, len(f.x), d.x, d.y, len(d.x), m.x, m.y, len(m.x),
            self.w_stall, self.w_idle, self.k_idle, self.w_cut, self.w_band, cap,
        )  # fmt: skip

    def add_torques(self, t: float, w: Vector, phi: Vector, F: Vector) -> float:
        tau = self.torque_and_slopes(t, w)[0]
        F[self.shaft] += tau
        return tau * float(w[self.shaft])

    def add_jacobian(self, t: float, w: Vector, phi: Vector, dFdw: Vector, dFdphi: Vector) -> None:
        _, d_w, d_body, d_wheels = self.torque_and_slopes(t, w)
        dFdw[self.shaft, self.shaft] += d_w
        if self.road is not None:
            dFdw[self.shaft, self.road.body] += d_body
            dFdw[self.shaft, self.road.wheels] += d_wheels


@dataclass
class RoadLimits:
    """What the engine controller limits at the road: the vehicle's speed (v_max, m/s) and
    its driven wheels' slip (traction control, slip_max, m/s), each falling to drag across
    its band (m/s). Shafts by index: the body, the driven wheels (the body's own without
    tyres); radius in m."""

    body: int
    wheels: int
    radius: float
    v_max: float = math.inf
    v_band: float = 1.0
    slip_max: float = math.inf
    slip_band: float = 1.0


@equation
def road_cap(
    w_body: float, w_wheels: float, radius: float, v_max: float, v_band: float,
    slip_max: float, slip_band: float,
) -> tuple[float, float, float]:  # fmt: skip
    """The torque fraction the speed limiter and traction control allow, and its derivatives
    by the body's and the driven wheels' speeds (rad/s)."""
    v = w_body * radius
    speed, d_speed = limiter_fraction(abs(v), v_max, v_band)
    slip = (w_wheels - w_body) * radius
    grip, d_grip = limiter_fraction(abs(slip), slip_max, slip_band)
    if speed <= grip:
        return speed, d_speed * radius * (1.0 if v >= 0.0 else -1.0), 0.0
    sgn = 1.0 if slip >= 0.0 else -1.0
    return grip, -d_grip * radius * sgn, d_grip * radius * sgn


def _build(spec: Checked, ctx: BuildContext) -> Engine:
    return Engine(
        spec["name"],
        ctx.shaft(spec["shaft"]),
        Curve.from_pairs(spec["full_load_rpm_nm"], RPM),
        Curve.from_pairs(spec["drag_rpm_nm"], RPM),
        Curve.from_pairs(spec["pedal_map"]),
        spec["idle_rpm"] * RPM,
        spec["idle_gain_nm_per_rpm"] / RPM,
        spec["stall_rpm"] * RPM,
        spec["pedal"],
        spec["torque_request"],
        spec["rev_limit_rpm"] * RPM,
        spec["rev_limit_band_rpm"] * RPM,
        tip_in_s=spec["tip_in_s"],
        tip_out_s=spec["tip_out_s"],
    )


register(
    "engine",
    ElementType(
        {
            "name": Field("name"),
            "shaft": Field("shaft"),
            "full_load_rpm_nm": Field("table", doc="[[rpm, N·m], ...] at full load"),
            "drag_rpm_nm": Field("table", doc="[[rpm, N·m], ...] at closed throttle (< 0)"),
            "pedal_map": Field("table", doc="[[pedal 0..1, torque fraction 0..1], ...]"),
            "idle_rpm": Field("positive", doc="idle speed, rpm"),
            "idle_gain_nm_per_rpm": Field("positive", doc="idle governor gain, N·m/rpm"),
            "stall_rpm": Field("nonneg", False, 300.0, "below this speed the engine is off, rpm"),
            "rev_limit_rpm": Field(
                "positive", False, math.inf, "the engine controller's fuel cut, rpm"
            ),
            "rev_limit_band_rpm": Field(
                "positive", False, 100.0, "the torque falls to drag over this band, rpm"
            ),
            "tip_in_s": Field(
                "nonneg", False, 0.0, "driveability filter as the pedal rises (closed loop), s"
            ),
            "tip_out_s": Field(
                "nonneg", False, 0.0, "driveability filter as the pedal falls (closed loop), s"
            ),
            "pedal": Field("signal", False, {"type": "input", "name": "pedal"}, "0..1"),
            "torque_request": Field(
                "signal",
                False,
                {"type": "input", "name": "T/request", "default": NO_LIMIT},
                "torque limit from the gearbox controller, N·m",
            ),
            "estimate": Field("bool", False, False, "the curves are engineering estimates"),
            "source": Field("str", False, None, "where the values come from"),
        },
        _build,
        "an engine with torque map, drag, idle governor and torque-reduction input",
    ),
)
