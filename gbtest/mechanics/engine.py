"""Engine: full-load torque curve, closed-throttle drag, pedal map, idle governor and the
controller's torque-reduction request, acting on the crankshaft.

    T_driver  = T_drag(w) + m(pedal) * (T_full(w) - T_drag(w))
    T_idle    = T_drag(w) + clamp(k_idle * (w_idle - w), 0, T_full(w) - T_drag(w))
    T_engine  = min(max(T_driver, T_idle), T_request)          (N·m; 0 below the stall speed)
"""

from __future__ import annotations

from dataclasses import dataclass

from gbtest.equations import Values, equation, interp
from gbtest.mechanics.network import Vector
from gbtest.mechanics.registry import BuildContext, ElementType, register
from gbtest.schema import Checked, Field
from gbtest.signals import Signal
from gbtest.tables import Curve
from gbtest.units import RPM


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
) -> tuple[float, float]:
    """Engine torque (N·m) at crankshaft speed w (rad/s), pedal 0..1 and the torque limit
    (N·m), and its derivative by w. The curves: full load and drag over w, the pedal map."""
    if w < w_stall:
        if w > 0.0:
            return interp(drag_x, drag_y, n_drag, w)
        return 0.0, 0.0
    full, d_full = interp(full_x, full_y, n_full, w)
    drag, d_drag = interp(drag_x, drag_y, n_drag, w)
    span, d_span = full - drag, d_full - d_drag
    m = interp(pedal_x, pedal_y, n_pedal, pedal)[0]
    driver, d_driver = drag + m * span, d_drag + m * d_span
    gov, d_gov = k_idle * (w_idle - w), -k_idle
    if gov <= 0.0:
        gov, d_gov = 0.0, 0.0
    elif gov >= span:
        gov, d_gov = span, d_span
    idle, d_idle = drag + gov, d_drag + d_gov
    best, d_best = (driver, d_driver) if driver >= idle else (idle, d_idle)
    if limit < best:
        return (limit, 0.0) if limit > drag else (drag, d_drag)
    return best, d_best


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

    def torque(self, t: float, w: float) -> float:
        return self.torque_and_slope(t, w)[0]

    def torque_and_slope(self, t: float, w: float) -> tuple[float, float]:
        """Engine torque (N·m) and its derivative by the crankshaft speed."""
        return self.torque_at(w, self.pedal.value(t), self.request.value(t))

    def driver_torque(self, w: float, pedal: float) -> float:
        """What the driver asks for (pedal map and idle governor, no torque limit), N·m."""
        return self.torque_at(w, pedal, 1e9)[0]

    def torque_at(self, w: float, pedal: float, limit: float) -> tuple[float, float]:
        f, d, m = self.full_load, self.drag, self.pedal_map
        return engine_torque(
            w, pedal, limit, f.x, f.y, len(f.x), d.x, d.y, len(d.x), m.x, m.y, len(m.x),
            self.w_stall, self.w_idle, self.k_idle,
        )  # fmt: skip

    def add_torques(self, t: float, w: Vector, phi: Vector, F: Vector) -> float:
        ws = float(w[self.shaft])
        tau = self.torque(t, ws)
        F[self.shaft] += tau
        return tau * ws

    def add_jacobian(self, t: float, w: Vector, phi: Vector, dFdw: Vector, dFdphi: Vector) -> None:
        dFdw[self.shaft, self.shaft] += self.torque_and_slope(t, float(w[self.shaft]))[1]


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
            "pedal": Field("signal", False, {"type": "input", "name": "pedal"}, "0..1"),
            "torque_request": Field(
                "signal",
                False,
                {"type": "input", "name": "T/request", "default": 1e9},
                "torque limit from the gearbox controller, N·m",
            ),
            "estimate": Field("bool", False, False, "the curves are engineering estimates"),
            "source": Field("str", False, None, "where the values come from"),
        },
        _build,
        "an engine with torque map, drag, idle governor and torque-reduction input",
    ),
)
