"""The acausal reference packed into arrays for its compiled right-hand side and Jacobian
(``acausal_kernel.py``), and the inputs it reads at an instant.

What is packed is what the Python evaluation (``mechanics.simulate``, ``hydraulics.acausal``)
reads from the components: their parameters as they are now, faults included (a fault that
switches re-packs, ``AcausalArrays.repack``), and what depends on the oil's temperature at
its reference values (the kernel sets them for the temperature of each call, as
``hydraulics.thermal.set_oil_temperature`` does). The mode systems are not packed: they are
the network's own, handed in per segment. The time signals stay Python: ``Inputs`` evaluates
them once per instant.

A network with a component the kernel does not know is not packed (``Unsupported``): the
plant then runs the Python evaluation.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from gbtest.hydraulics.acausal import AcausalHydraulics
from gbtest.hydraulics.actuation import Actuation, selector_name
from gbtest.hydraulics.circuit import SELECTORS, Circuit
from gbtest.hydraulics.oil import laminar_resistance
from gbtest.mechanics.converter import TorqueConverter
from gbtest.mechanics.engine import Engine
from gbtest.mechanics.loads import Drag, QuadraticSpeedTorque, SpringDamper, TorqueSource
from gbtest.mechanics.network import Network
from gbtest.mechanics.tyre import AxleLoad
from gbtest.mechanics.vehicle import CosGrade, RoadLoad
from gbtest.plant import acausal_layout as AL
from gbtest.plant import causal_layout as CL
from gbtest.plant.causal_pack import _routing, pack_friction
from gbtest.signals import Constant, Held, InputRef, Override, Pulse, Signal, Step, Sum, Table
from gbtest.tables import Curve


class Unsupported(Exception):
    """The network or circuit has what the compiled evaluation does not cover."""


@dataclass
class AcausalArrays:
    """The packed tables the kernel reads (``acausal_layout``) and what they were packed
    from."""

    R: np.ndarray
    Z: np.ndarray
    MU: np.ndarray
    TAB: np.ndarray
    signals: list[Signal]  # the input columns after the hydraulics', in order
    circuit: Circuit
    net: Network
    hyd: AcausalHydraulics

    def repack(self) -> None:
        """Every row again from the components as they are now (a fault switched)."""
        fresh = pack(self.circuit, self.net, self.hyd)
        self.R[...], self.Z[...], self.MU[...] = fresh.R, fresh.Z, fresh.MU


class _Tables:
    """Rows of the Z and R tables, section by section, in the layout's order."""

    def __init__(self) -> None:
        self.irows: list[list[float]] = []
        self.rrows: list[list[float]] = []
        self.start = [0] * AL.N_SECTIONS
        self.count = [0] * AL.N_SECTIONS

    def section(self, s: int) -> None:
        self.start[s] = AL.FIRST_ROW + len(self.irows)

    def row(self, s: int, ints: Mapping[int, int], reals: Mapping[int, float]) -> None:
        self.irows.append(_fill(ints, AL.I_WIDTH, -1))
        self.rrows.append(_fill(reals, AL.R_WIDTH, 0.0))
        self.count[s] += 1


def _fill(cols: Mapping[int, float], width: int, empty: float) -> list[float]:
    out: list[float] = [empty] * max(width, max(cols, default=-1) + 1)
    for c, v in cols.items():
        out[c] = v
    return out


def _table(rows: list[list[float]], width: int, dtype: type) -> np.ndarray:
    out: np.ndarray = np.zeros((len(rows), width), dtype=dtype)
    for i, r in enumerate(rows):
        out[i, : len(r)] = r
    return out


def pack(circuit: Circuit, net: Network, hyd: AcausalHydraulics) -> AcausalArrays:
    """The compiled evaluation's tables for this plant; Unsupported where it cannot be."""
    tb = _Tables()
    signals: list[Signal] = []
    u_first = 1 + len(circuit.eds) + len(circuit.routing.mvs)  # after selector, EDS, MVs

    def column(sig: Signal) -> int:
        signals.append(sig)
        return u_first + len(signals) - 1

    _hydraulics(tb, circuit, net, hyd)
    _friction(tb, net, hyd, column)
    tab_rows: list[list[float]] = []
    _loads(tb, net, column, tab_rows)
    tb.section(AL.S_CON)
    for c in net.constraints:
        row = net.constraint_row(c.coefs)
        tb.row(
            AL.S_CON,
            {AL.CON_CARRIER: c.carrier, AL.CON_HEAT: int(c.name in net.heated)},
            {AL.CON_LOSS: c.loss, **{AL.CON_ROW + i: float(v) for i, v in enumerate(row)}},
        )
    tb.section(AL.S_ROUTE)
    for r in _routing(circuit, hyd.node_ix):
        tb.row(AL.S_ROUTE, {i: int(v) for i, v in enumerate(r)}, {})

    misc_i = {
        AL.M_N: net.n, AL.M_IX0: hyd.ix0, AL.M_IE0: hyd.ie0, AL.M_IQ0: hyd.iq0, AL.M_IT: hyd.it,
        AL.M_NS: hyd.n_states, AL.M_U_EDS: 1, AL.M_U_MV: 1 + len(circuit.eds),
        AL.M_THERMAL: int(circuit.thermal is not None),
        AL.M_VISC: int(circuit.oil.walther is not None), AL.M_LOSSY: int(net.lossy),
        AL.M_NMV: len(circuit.routing.mvs),
    }  # fmt: skip
    oil, th, walther = circuit.oil, circuit.thermal, circuit.oil.walther
    misc_r = {
        AL.O_AIR: oil.air_fraction, AL.O_POLY: oil.polytropic_index, AL.O_E_OIL: oil.bulk_modulus,
        AL.O_PL2: oil.p_laminar * oil.p_laminar, AL.O_CD: oil.discharge_coefficient,
        AL.O_SQ: math.sqrt(2.0 / oil.density), AL.O_DENSITY: oil.density, AL.O_EX_AREA: hyd.ex_area,
    }  # fmt: skip
    if walther is not None:
        misc_r[AL.O_WALTHER_A], misc_r[AL.O_WALTHER_B] = walther.constants
        misc_r[AL.O_NU_REF] = walther.nu_ref
    if th is not None:
        misc_r[AL.O_HEAT_C], misc_r[AL.O_COOLER_G] = th.heat_capacity, th.cooler_conductance
        misc_r[AL.O_COOLANT] = th.coolant_c
    width_i = max([AL.I_WIDTH, AL.N_SECTIONS, AL.M_WIDTH, *(len(r) for r in tb.irows)])
    width_r = max([AL.R_WIDTH, AL.O_WIDTH, *(len(r) for r in tb.rrows)])
    header_i: list[list[float]] = [
        [float(v) for v in tb.start],
        [float(v) for v in tb.count],
        _fill(misc_i, width_i, 0),
    ]
    Z = _table([*header_i, *tb.irows], width_i, np.int64)
    R = _table([[], [], _fill(misc_r, width_r, 0.0), *tb.rrows], width_r, np.float64)
    MU = np.zeros((len(net.friction), CL.MU_WIDTH))
    fint = np.zeros((len(net.friction), CL.FI_WIDTH), dtype=np.int64)
    freal = np.zeros((len(net.friction), CL.FR_WIDTH))
    for k, e in enumerate(net.friction):
        for tab, most in ((e.mu_pos, CL.MU_POINTS), (e.mu_pressure, CL.MUP_POINTS),
                          (e.mu_temperature, CL.MUT_POINTS)):  # fmt: skip
            if len(tab.w) > most:
                raise Unsupported(f"{e.name}: a table of more than {most} points")
        pack_friction(e, k, fint, freal, MU)
    width_t = max([1, *(len(r) for r in tab_rows)])
    TAB = _table(tab_rows, width_t, np.float64)
    return AcausalArrays(R, Z, MU, TAB, signals, circuit, net, hyd)


def _hydraulics(tb: _Tables, circuit: Circuit, net: Network, hyd: AcausalHydraulics) -> None:
    tb.section(AL.S_NODE)
    for i in range(hyd.nn):
        chamber_of = hyd.cyl_node.index(i) if hyd.V[i] == 0.0 else -1
        tb.row(AL.S_NODE, {AL.NODE_CYL: chamber_of}, {AL.NODE_V: hyd.V[i]})
    tb.section(AL.S_PUMP)
    for p, s in zip(circuit.pumps, hyd.pump_shaft, strict=True):
        tb.row(
            AL.S_PUMP,
            {AL.PUMP_SHAFT: s, AL.PUMP_OUT: hyd.node_ix[p.out]},
            {AL.PUMP_SHARE: p.delivery, AL.PUMP_FLOW: p.flow_per_rad, AL.PUMP_LEAK_REF: p.leakage,
             AL.PUMP_TORQUE: p.torque_per_pa, AL.PUMP_RATIO: p.viscosity_ratio},
        )  # fmt: skip
    tb.section(AL.S_ORIFICE)
    for o in circuit.orifices:
        area = math.pi * o.diameter**2 / 4.0  # as the Python evaluation computes it
        tb.row(AL.S_ORIFICE, {AL.ORF_A: hyd.ix(o.a), AL.ORF_B: hyd.ix(o.b)}, {AL.ORF_AREA: area})
    tb.section(AL.S_REGULATOR)
    for r in circuit.regulators:
        tb.row(
            AL.S_REGULATOR,
            {AL.REG_NODE: hyd.node_ix[r.node], AL.REG_PILOT: hyd.node_ix[r.pilot]},
            {AL.REG_P0: r.p0, AL.REG_GAIN: r.gain, AL.REG_P_MAX: r.p_max, AL.REG_BAND: r.band,
             AL.REG_AREA: r.area_max},
        )  # fmt: skip
    tb.section(AL.S_VALVE)
    for v in circuit.valves:
        tb.row(
            AL.S_VALVE,
            {AL.VAL_SUPPLY: hyd.node_ix[v.supply], AL.VAL_OUT: hyd.node_ix[v.out],
             AL.VAL_PILOT: hyd.node_ix[v.pilot] if v.pilot else -1},
            {AL.VAL_SET: v.set, AL.VAL_GAIN: v.gain, AL.VAL_OFFSET: v.offset,
             AL.VAL_BAND: v.band, AL.VAL_AREA: v.area_max},
        )  # fmt: skip
    tb.section(AL.S_EDS)
    for d in circuit.eds:
        i_low, i_high = d.current_band
        tb.row(
            AL.S_EDS,
            {AL.EDS_SUPPLY: hyd.node_ix[d.supply], AL.EDS_OUT: hyd.node_ix[d.out],
             AL.EDS_RISING: int(d.rising)},
            {AL.EDS_I_LOW: i_low, AL.EDS_I_HIGH: i_high, AL.EDS_P_MAX: d.p_max,
             AL.EDS_LAG: d.lag, AL.EDS_STUCK: d.stuck, AL.EDS_BAND: d.band,
             AL.EDS_AREA: d.area_max},
        )  # fmt: skip
    tb.section(AL.S_CYL)
    oil = circuit.oil
    for c, cyl in enumerate(hyd.cyl):
        cf = cyl.centrifugal
        tb.row(
            AL.S_CYL,
            {AL.CYL_NODE: hyd.cyl_node[c],
             AL.CYL_FEED: hyd.node_ix[cyl.feed] if cyl.feed is not None else -1,
             AL.CYL_CF_SHAFT: hyd.cf_shaft[c]},
            {AL.CYL_AREA: cyl.area, AL.CYL_F0: cyl.spring_preload, AL.CYL_K: cyl.spring_rate,
             AL.CYL_STROKE: cyl.stroke, AL.CYL_K_PACK: cyl.pack_stiffness,
             AL.CYL_DAMPING: cyl.seal_damping, AL.CYL_DEAD: cyl.dead_volume,
             AL.CYL_FEED_AREA: math.pi * cyl.feed_diameter**2 / 4.0,
             AL.CYL_LEAK_REF: cyl.leakage, AL.CYL_LEAK_EXTRA: cyl.extra_leakage,
             AL.CYL_R_PER_NU: laminar_resistance(
                 oil.density, 1.0, cyl.passage_length, cyl.passage_diameter),
             AL.CYL_CF: cf.coefficient(oil.density) if cf is not None else 0.0,
             AL.CYL_R_FIXED: cyl.r_passage, AL.CYL_RATIO_FIXED: cyl.viscosity_ratio},
        )  # fmt: skip


def _friction(
    tb: _Tables, net: Network, hyd: AcausalHydraulics, column: Callable[[Signal], int]
) -> None:
    tb.section(AL.S_FRICTION)
    for k, e in enumerate(net.friction):
        c = hyd.element_cyl.get(k, -1)
        d, d_max = e.drag_ref or (e.drag, e.drag_max)
        tb.row(
            AL.S_FRICTION,
            {AL.FR_A: e.a, AL.FR_B: e.b, AL.FR_ONE_WAY: int(e.one_way), AL.FR_CYL: c,
             AL.FR_U_FN: column(e.f_normalized) if c < 0 else -1,
             AL.FR_U_ROAD: column(e.road) if e.road is not None else -1,
             AL.FR_HEAT: int(e.name in net.heated)},
            {AL.FR_FN_MAX: e.fn_max, AL.FR_CGEO: e.cgeo, AL.FR_PEAK: e.holding_peak,
             AL.FR_LOW: e.release_torque, AL.FR_DRAG_REF: d, AL.FR_DRAG_MAX_REF: d_max,
             AL.FR_MU_FACTOR: e.mu_factor, AL.FR_TRANSFER: e.transfer,
             AL.FR_DRAG_MAX_FIXED: e.drag_max},
        )  # fmt: skip


def _loads(
    tb: _Tables, net: Network, column: Callable[[Signal], int], tab_rows: list[list[float]]
) -> None:
    def curves(*cs: Curve) -> dict[int, int]:
        first = len(tab_rows)
        for cv in cs:
            tab_rows.extend([list(cv.x), list(cv.y)])
        return {AL.LD_TAB: first, **{AL.LD_N0 + i: len(cv.x) for i, cv in enumerate(cs)}}

    tb.section(AL.S_LOAD)
    for ld in net.loads:
        heat = {AL.LD_HEAT: int(ld.name in net.heated)}
        if isinstance(ld, Engine):
            r = ld.road
            ints = {AL.LD_KIND: AL.LOAD_ENGINE, AL.LD_S0: ld.shaft, AL.LD_U0: column(ld.pedal),
                    AL.LD_U1: column(ld.request), AL.LD_S1: r.body if r else -1,
                    AL.LD_S2: r.wheels if r else -1,
                    **curves(ld.full_load, ld.drag, ld.pedal_map), **heat}  # fmt: skip
            reals = {
                AL.ENG_W_STALL: ld.w_stall,
                AL.ENG_W_IDLE: ld.w_idle,
                AL.ENG_K_IDLE: ld.k_idle,
                AL.ENG_W_CUT: ld.w_cut,
                AL.ENG_W_BAND: ld.w_band,
            }
            if r is not None:
                reals |= {AL.ENG_RADIUS: r.radius, AL.ENG_V_MAX: r.v_max,
                          AL.ENG_V_BAND: r.v_band, AL.ENG_SLIP_MAX: r.slip_max,
                          AL.ENG_SLIP_BAND: r.slip_band}  # fmt: skip
            tb.row(AL.S_LOAD, ints, reals)
        elif isinstance(ld, TorqueConverter):
            ints = {AL.LD_KIND: AL.LOAD_CONVERTER, AL.LD_S0: ld.impeller, AL.LD_S1: ld.turbine,
                    **curves(ld.capacity, ld.torque_ratio), **heat}  # fmt: skip
            tb.row(AL.S_LOAD, ints, {})
        elif isinstance(ld, RoadLoad):
            tb.row(
                AL.S_LOAD,
                {AL.LD_KIND: AL.LOAD_ROAD, AL.LD_S0: ld.shaft, AL.LD_U0: column(ld.grade), **heat},
                {AL.ROAD_MASS: ld.mass, AL.ROAD_RADIUS: ld.radius, AL.ROAD_CW_AREA: ld.cw_area,
                 AL.ROAD_RHO: ld.rho_air},
            )  # fmt: skip
        elif isinstance(ld, SpringDamper):
            tb.row(
                AL.S_LOAD,
                {AL.LD_KIND: AL.LOAD_SPRING, AL.LD_S0: ld.a, AL.LD_S1: ld.b, **heat},
                {AL.SPRING_C: ld.c, AL.SPRING_D: ld.d, AL.SPRING_PHI0: ld.phi_rel0},
            )
        elif isinstance(ld, Drag):
            tb.row(
                AL.S_LOAD,
                {AL.LD_KIND: AL.LOAD_DRAG, AL.LD_S0: ld.shaft, **heat},
                {AL.DRAG_D1: ld.d1, AL.DRAG_D2: ld.d2},
            )
        elif isinstance(ld, TorqueSource):
            tb.row(
                AL.S_LOAD,
                {AL.LD_KIND: AL.LOAD_TORQUE, AL.LD_S0: ld.shaft, AL.LD_U0: column(ld.tau), **heat},
                {},
            )
        elif isinstance(ld, QuadraticSpeedTorque):
            tb.row(
                AL.S_LOAD,
                {AL.LD_KIND: AL.LOAD_QUADRATIC, AL.LD_S0: ld.shaft,
                 AL.LD_FLAG: int(ld.both_directions), **heat},
                {AL.QUAD_TAU: ld.tau_nominal, AL.QUAD_W: ld.w_nominal},
            )  # fmt: skip
        else:
            raise Unsupported(f"the load {ld.name!r} ({type(ld).__name__})")


def _constant(sig: Signal) -> bool:
    """Whether the signal holds one value for the whole run (its value is then packed once):
    a constant, an input bound to one or left at its default, a function of constants."""
    if isinstance(sig, Constant):
        return True
    if isinstance(sig, InputRef):
        return sig.target is None or _constant(sig.target)
    if isinstance(sig, CosGrade | AxleLoad):
        return _constant(sig.grade)
    if isinstance(sig, Sum):
        return all(_constant(p) for p in sig.parts)
    return False


def _stepwise(sig: Signal) -> bool:
    """Whether the signal is constant between its discontinuities (the simulator's time
    events, so constant on each interval between two of them): a held controller output, a
    step, a pulse, a table of steps, a function of such."""
    if _constant(sig) or isinstance(sig, Step | Pulse | Held):
        return True
    if isinstance(sig, Table):
        ts, ys = sig.times, sig.values
        return all(ys[i] == ys[i + 1] or ts[i] == ts[i + 1] for i in range(len(ts) - 1))
    if isinstance(sig, InputRef):
        return sig.target is None or _stepwise(sig.target)
    if isinstance(sig, CosGrade | AxleLoad):
        return _stepwise(sig.grade)
    if isinstance(sig, Override):
        return _stepwise(sig.base)
    if isinstance(sig, Sum):
        return all(_stepwise(p) for p in sig.parts)
    return False


class Inputs:
    """The input row the kernel reads at an instant: the selector's position (P R N D as
    0-3), the EDS currents, the MV valve positions, then the packed signals' values. What
    holds one value for the run is evaluated once; what is constant between the run's time
    events (``intervals``), once per interval."""

    def __init__(self, act: Actuation, signals: list[Signal]) -> None:
        self.act = act
        sel = act.selector
        mvs = [act.mv[name] for name in act.circuit.routing.mvs]
        # (column, its value at t, its values at many instants), for every column
        cols: list[tuple[Callable[[float], float], Callable[[np.ndarray], np.ndarray]]] = [
            (lambda t: _selector(sel.value(t)), lambda ts: _selectors(sel.sample(ts)))
        ]
        cols += [(s.value, s.sample) for s in act.eds]
        cols += [(m.position, m.sample) for m in mvs]
        cols += [(s.value, s.sample) for s in signals]
        sigs: list[Signal | None] = [sel, *act.eds, *([None] * len(mvs)), *signals]
        fixed = [s is not None and _constant(s) for s in sigs]
        stepwise = [s is not None and not c and _stepwise(s) for s, c in zip(sigs, fixed,
                    strict=True)]  # fmt: skip
        self.template = np.array([f(0.0) if c else 0.0 for (f, _), c in zip(cols, fixed,
                                  strict=True)], dtype=np.float64)  # fmt: skip
        self.varying = np.array([j for j, c in enumerate(fixed) if not c], dtype=np.int64)
        self.first_signal = len(cols) - len(signals)
        self._value = [cols[j][0] for j in self.varying]
        self._sample = [cols[j][1] for j in self.varying]
        self._steps = np.array([j for j in self.varying if stepwise[j]], dtype=np.int64)
        self._steps_value = [cols[j][0] for j in self._steps]
        self._moving = np.array([j for j in self.varying if not stepwise[j]], dtype=np.int64)
        self._moving_value = [cols[j][0] for j in self._moving]
        self._breaks: list[float] = []  # the run's time events: no stepwise column jumps between
        self._t = math.nan
        self._u = self.template
        self._k = -1  # the interval the stepwise columns of _base hold on
        self._base = self.template

    def forget(self) -> None:
        """The signals may have changed (a closed-loop input set, a spool stuck)."""
        self._t = math.nan
        self._k = -1
        self._breaks = []

    def intervals(self, breaks: list[float]) -> None:
        """The time events of the run from now on (sorted): a stepwise column holds its value
        from one to the next (its value at an event is its value after it)."""
        self._breaks = breaks
        self._k = -1

    def at(self, t: float) -> np.ndarray:
        """The row at t (the last one again when t is the last instant asked for: the solver
        asks for one instant many times)."""
        if t == self._t:
            return self._u
        if not self._breaks:
            u = self.template.copy()
            u[self.varying] = [f(t) for f in self._value]
        else:
            k = bisect_right(self._breaks, t)  # t in [breaks[k - 1], breaks[k])
            if k != self._k:
                self._base = self.template.copy()
                self._base[self._steps] = [f(t) for f in self._steps_value]
                self._k = k
            u = self._base.copy()
            u[self._moving] = [f(t) for f in self._moving_value]
        self._t, self._u = t, u
        return u

    def rows(self, ts: np.ndarray) -> np.ndarray:
        """The drivetrain's columns at many instants, each signal sampled at once (what
        the kernel's evaluate reads: a result's rows need no hydraulic derivatives, so the
        selector's, the EDS' and the MVs' columns are left as at the start)."""
        U = np.empty((len(ts), len(self.template)))
        U[:] = self.template
        for j, f in zip(self.varying, self._sample, strict=True):
            if j >= self.first_signal:
                U[:, j] = f(ts)
        return U


def _selector(code: float) -> float:
    """The selector's position 0-3 (P R N D) as Actuation.routing reads its code."""
    return float(SELECTORS.index(selector_name(code)))


def _selectors(codes: np.ndarray) -> np.ndarray:
    i = np.round(codes)  # half to even, as selector_name rounds
    return np.where((i >= 0.0) & (i < len(SELECTORS)), i, float(SELECTORS.index("N")))
