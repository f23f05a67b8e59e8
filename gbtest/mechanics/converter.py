"""Hydrodynamic torque converter between impeller (pump) and turbine shafts.

Capacity factor K = w_p / sqrt(T_p) and torque ratio TR = T_t / T_p over the speed ratio
SR = w_t / w_p (docs/hydraulics.md §4, ADVISOR TX_AUTO4):

    T_p = C(SR) * w_p²,  C = 1/K²,   T_t = TR(SR) * T_p        (drive, w_t <= w_p)
    T_p = T_t = -C(w_p/w_t) * w_t²                              (overrun: coupling, TR = 1)

C falls to zero at SR = 1, so the torque is continuous through the coupling point. The lock-up
clutch is an ordinary friction element between the same two shafts.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

from gbtest.equations import Values, equation, interp
from gbtest.errors import InputError
from gbtest.mechanics.network import Vector
from gbtest.mechanics.registry import BuildContext, ElementType, register
from gbtest.schema import Checked, Field
from gbtest.tables import Curve
from gbtest.units import RPM


@equation
def converter_torques(
    wp: float,
    wt: float,
    cap_x: Values,
    cap_y: Values,
    n_cap: int,
    tr_x: Values,
    tr_y: Values,
    n_tr: int,
) -> tuple[float, float]:
    """(impeller load torque T_p, turbine torque T_t), N·m, at the impeller and turbine
    speeds (rad/s), from the capacity C(SR) and torque ratio TR(SR) curves."""
    if wp <= 0.0 and wt <= 0.0:
        return 0.0, 0.0
    if wt <= wp:
        sr = max(wt, 0.0) / wp
        tp = interp(cap_x, cap_y, n_cap, sr)[0] * wp * wp
        return tp, interp(tr_x, tr_y, n_tr, sr)[0] * tp
    sr = max(wp, 0.0) / wt
    tp = -interp(cap_x, cap_y, n_cap, sr)[0] * wt * wt
    return tp, tp


@equation
def converter_slopes(
    wp: float,
    wt: float,
    cap_x: Values,
    cap_y: Values,
    n_cap: int,
    tr_x: Values,
    tr_y: Values,
    n_tr: int,
) -> tuple[float, float, float, float]:
    """The derivatives of converter_torques: dT_p/dw_p, dT_p/dw_t, dT_t/dw_p, dT_t/dw_t."""
    if wp <= 0.0 and wt <= 0.0:
        return 0.0, 0.0, 0.0, 0.0
    if wt <= wp:
        pos = wt > 0.0
        sr = wt / wp if pos else 0.0
        c, dc = interp(cap_x, cap_y, n_cap, sr)
        tr, dtr = interp(tr_x, tr_y, n_tr, sr)
        dsr_p, dsr_t = (-wt / (wp * wp), 1.0 / wp) if pos else (0.0, 0.0)
        tp = c * wp * wp
        dtp_p = 2.0 * c * wp + dc * dsr_p * wp * wp
        dtp_t = dc * dsr_t * wp * wp
        return dtp_p, dtp_t, tr * dtp_p + dtr * dsr_p * tp, tr * dtp_t + dtr * dsr_t * tp
    pos = wp > 0.0
    sr = wp / wt if pos else 0.0
    c, dc = interp(cap_x, cap_y, n_cap, sr)
    dsr_p, dsr_t = (1.0 / wt, -wp / (wt * wt)) if pos else (0.0, 0.0)
    dtp_p = -dc * dsr_p * wt * wt
    dtp_t = -(2.0 * c * wt + dc * dsr_t * wt * wt)
    return dtp_p, dtp_t, dtp_p, dtp_t


@dataclass
class TorqueConverter:
    name: str
    impeller: int
    turbine: int
    capacity: Curve  # SR -> C = 1/K², N·m/(rad/s)²
    torque_ratio: Curve  # SR -> TR

    def torques(self, wp: float, wt: float) -> tuple[float, float]:
        """(impeller load torque T_p, turbine torque T_t), N·m."""
        c, r = self.capacity, self.torque_ratio
        return converter_torques(wp, wt, c.x, c.y, len(c.x), r.x, r.y, len(r.x))

    def jacobian(self, wp: float, wt: float) -> tuple[float, float, float, float]:
        """dT_p/dw_p, dT_p/dw_t, dT_t/dw_p, dT_t/dw_t."""
        c, r = self.capacity, self.torque_ratio
        return converter_slopes(wp, wt, c.x, c.y, len(c.x), r.x, r.y, len(r.x))

    def add_jacobian(self, t: float, w: Vector, phi: Vector, dFdw: Vector, dFdphi: Vector) -> None:
        i, j = self.impeller, self.turbine
        pp, pt, tp, tt = self.jacobian(float(w[i]), float(w[j]))
        dFdw[i, i] -= pp
        dFdw[i, j] -= pt
        dFdw[j, i] += tp
        dFdw[j, j] += tt

    def add_torques(self, t: float, w: Vector, phi: Vector, F: Vector) -> float:
        wp, wt = float(w[self.impeller]), float(w[self.turbine])
        tp, tt = self.torques(wp, wt)
        F[self.impeller] -= tp
        F[self.turbine] += tt
        return -tp * wp + tt * wt


def _build(spec: Checked, ctx: BuildContext) -> TorqueConverter:
    rows = spec["characteristic"]
    sr = [r[0] for r in rows if r]
    if (
        any(len(r) != 3 for r in rows)
        or any(b <= a for a, b in itertools.pairwise(sr))
        or any(not (r[1] > 0.0 and r[2] > 0.0) for r in rows)
    ):
        raise InputError(
            ctx.file,
            f"converter {spec['name']!r}.characteristic",
            "expected rows [speed ratio, torque ratio > 0, K > 0 rpm/sqrt(N·m)], speed ratio "
            "increasing",
        )
    if sr[0] != 0.0 or sr[-1] >= 1.0:
        raise InputError(
            ctx.file,
            f"converter {spec['name']!r}.characteristic",
            "speed ratios must start at 0 and stay below 1 (the coupling point is added)",
        )
    k = [r[2] * RPM * spec["k_scale"] for r in rows]
    capacity = Curve([*sr, 1.0], [*(1.0 / (x * x) for x in k), 0.0])
    ratio = Curve([*sr, 1.0], [*(r[1] for r in rows), 1.0])
    return TorqueConverter(
        spec["name"], ctx.shaft(spec["impeller"]), ctx.shaft(spec["turbine"]), capacity, ratio
    )


register(
    "converter",
    ElementType(
        {
            "name": Field("name"),
            "impeller": Field("shaft"),
            "turbine": Field("shaft"),
            "characteristic": Field(
                "rows", doc="[[speed ratio, torque ratio, K rpm/sqrt(N·m)], ...]"
            ),
            "k_scale": Field("positive", False, 1.0, "scale on K (matches the engine)"),
            "estimate": Field("bool", False, False, "the values are engineering estimates"),
            "source": Field("str", False, None, "where the values come from"),
        },
        _build,
        "a torque converter (capacity factor and torque ratio over speed ratio)",
    ),
)
