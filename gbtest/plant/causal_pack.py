"""Causal formulation: the circuit and drivetrain packed into arrays for the compiled step.

The same circuit file and drivetrain network as the acausal formulation; see
``causal_kernel.py`` for the equations. What is packed here, and how:

* mode systems: for every set of stuck friction elements (a bit mask), the operators of the
  network's saddle-point solve, with the row of element k at ``nc + k``;
* valve operations in evaluation order (each reads values computed before it in the step,
  the causal chain supply -> pilot -> EDS -> channels);
* cylinders, routing tables by selector and MV bits, the shift valves' dead times and travel;
* the plant faults (``gbtest.plant.faults``) as the components carry them: when a fault
  switches, the plant re-packs the row of the component it set (``CausalArrays.repack``).

The columns of every array are named in ``causal_layout.py``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gbtest.errors import InputError, SimulationError
from gbtest.hydraulics.actuation import Actuation
from gbtest.hydraulics.circuit import TANK, Circuit, Cylinder, Eds, Mv, Pump
from gbtest.hydraulics.oil import Oil, laminar_resistance
from gbtest.mechanics.converter import TorqueConverter
from gbtest.mechanics.engine import Engine
from gbtest.mechanics.friction import BACKWARD, FORWARD, STUCK, FrictionElement
from gbtest.mechanics.gearbox import gear_codes, gearbox_of
from gbtest.mechanics.loads import Drag, SpringDamper
from gbtest.mechanics.network import Network, Vector
from gbtest.mechanics.tyre import AxleLoad
from gbtest.mechanics.vehicle import CosGrade, RoadLoad
from gbtest.memo import Memo, array_digest, memo
from gbtest.plant import causal_layout as L
from gbtest.plant.causal_inputs import sample_columns
from gbtest.plant.causal_layout import INPUT_COLUMNS, TAB
from gbtest.plant.causal_specialise import Structure, structure_of
from gbtest.plant.flat import Flat, flatten
from gbtest.signals import InputRef, Signal
from gbtest.tables import Curve

MAX_ELEMENTS = 12  # 2^12 mode configurations are precomputed


def _curve_rows(c: Curve, tab: Vector, row: int) -> int:
    if len(c.x) > tab.shape[1]:
        raise InputError("", "curve", f"at most {tab.shape[1]} points in a table of the model")
    tab[row, : len(c.x)] = c.x
    tab[row + 1, : len(c.y)] = c.y
    return len(c.x)


def engine_tables(eng: Engine, width: int = TAB) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The engine as compiled code reads it: its integers (L.ENG_I_*: shafts, points per
    curve), its reals (L.ENG_R_*) and its curves (L.ENG_TAB_* rows of ``width`` points)."""
    eng_tab = np.zeros((L.ENG_TAB_ROWS, width))
    eng_i = np.zeros(L.ENG_I_WIDTH, dtype=np.int64)
    eng_i[L.ENG_SHAFT] = eng.shaft
    eng_i[L.ENG_N_FULL] = _curve_rows(eng.full_load, eng_tab, L.ENG_TAB_FULL)
    eng_i[L.ENG_N_DRAG] = _curve_rows(eng.drag, eng_tab, L.ENG_TAB_DRAG)
    eng_i[L.ENG_N_PEDAL] = _curve_rows(eng.pedal_map, eng_tab, L.ENG_TAB_PEDAL)
    eng_i[L.ENG_BODY], eng_i[L.ENG_WHEELS] = -1, -1
    eng_r = np.zeros(L.ENG_R_WIDTH)
    eng_r[L.ENG_W_IDLE], eng_r[L.ENG_K_IDLE], eng_r[L.ENG_W_STALL] = (
        eng.w_idle,
        eng.k_idle,
        eng.w_stall,
    )
    eng_r[L.ENG_W_CUT], eng_r[L.ENG_W_BAND] = eng.w_cut, eng.w_band
    if eng.road is not None:
        r = eng.road
        eng_i[L.ENG_BODY], eng_i[L.ENG_WHEELS] = r.body, r.wheels
        eng_r[L.ENG_V_MAX], eng_r[L.ENG_V_BAND] = r.v_max, r.v_band
        eng_r[L.ENG_SLIP_MAX], eng_r[L.ENG_SLIP_BAND] = r.slip_max, r.slip_band
        eng_r[L.ENG_ROAD_RADIUS] = r.radius
    return eng_i, eng_r, eng_tab


def eds_decay(h: float, tau: float) -> float:
    """Decay of an EDS set-point lag over one step h (s) with time constant tau (s)."""
    return math.exp(-h / tau)


def eds_row(d: Eds, h: float) -> np.ndarray:
    """An EDS as the kernel reads it, its faults included."""
    row = np.zeros(L.EDS_WIDTH)
    row[L.EDS_RISING] = 1.0 if d.rising else 0.0
    (row[L.EDS_I_LOW], row[L.EDS_I_HIGH]), row[L.EDS_P_MAX] = d.current_band, d.p_max
    row[L.EDS_DECAY] = eds_decay(h, d.lag)
    row[L.EDS_STUCK] = d.stuck
    return row


def mv_row(m: Mv) -> np.ndarray:
    """A shift valve as the kernel reads it: dead times, travel and its stuck position."""
    row = np.zeros(L.MV_R_WIDTH)
    row[L.MV_ON_DELAY], row[L.MV_OFF_DELAY], row[L.MV_TRAVEL] = m.on_delay, m.off_delay, m.travel
    row[L.MV_STUCK] = m.stuck
    return row


def mv_settled(command: float) -> np.ndarray:
    """The state of a shift valve settled at its solenoid's command."""
    row = np.zeros(L.MVS_WIDTH)
    m0 = 1.0 if command > 0.5 else 0.0
    row[L.MVS_POSITION], row[L.MVS_TARGET], row[L.MVS_START] = m0, m0, -1.0
    return row


def cylinder_row(cyl: Cylinder, oil: Oil, exhaust_diameter: float) -> np.ndarray:
    """A cylinder's parameters as the kernel reads them, its extra leakage included."""
    cf = cyl.centrifugal
    kcoef = oil.discharge_coefficient * math.sqrt(2.0 / oil.density)
    row = np.zeros(L.CYL_R_WIDTH)
    row[L.CYL_AREA] = cyl.area
    row[L.CYL_F0] = cyl.spring_preload
    row[L.CYL_K] = cyl.spring_rate
    row[L.CYL_STROKE] = cyl.stroke
    row[L.CYL_K_PACK] = cyl.pack_stiffness
    row[L.CYL_LEAK] = cyl.seal_leakage
    row[L.CYL_K_FEED] = kcoef * math.pi * cyl.feed_diameter**2 / 4.0
    row[L.CYL_CF] = cf.coefficient(oil.density) if cf is not None else 0.0
    row[L.CYL_K_EXHAUST] = kcoef * (math.pi * exhaust_diameter**2 / 4.0)
    row[L.CYL_R_LAM] = cyl.r_passage
    row[L.CYL_LEAK_REF], row[L.CYL_LEAK_EXTRA] = cyl.leakage, cyl.extra_leakage
    row[L.CYL_R_PER_NU] = laminar_resistance(
        oil.density, 1.0, cyl.passage_length, cyl.passage_diameter
    )
    return row


def pack_friction(
    e: FrictionElement, k: int, fint: np.ndarray, freal: np.ndarray, fmu: np.ndarray
) -> None:
    """Row k of the friction arrays from element e as it is now (its faults and the oil's
    temperature included): a failed freewheel is a plain brake, a mu_factor and the oil's
    temperature scale the mu table (FR_MU_K), the film's drag is the viscosity's."""
    fint[k, L.FI_ONE_WAY] = 1 if e.one_way else 0
    freal[k, L.FR_CGEO], freal[k, L.FR_PEAK] = e.cgeo, e.holding_peak
    freal[k, L.FR_FN_MAX], freal[k, L.FR_LOW] = e.fn_max, e.release_torque
    freal[k, L.FR_DRAG], freal[k, L.FR_DRAG_MAX] = e.drag, e.drag_max
    freal[k, L.FR_MU_K], freal[k, L.FR_MU_FAULT] = e.mu_factor * e.k_temp, e.mu_factor
    freal[k, L.FR_DRAG_REF], freal[k, L.FR_DRAG_MAX_REF] = e.drag_ref or (e.drag, e.drag_max)
    npts = len(e.mu_pos.w)
    fmu[k, L.MU_N] = npts
    fmu[k, L.MU_W : L.MU_W + npts] = e.mu_pos.w
    fmu[k, L.MU_MU : L.MU_MU + npts] = e.mu_pos.mu
    npp = len(e.mu_pressure.w)
    fmu[k, L.MUP_N] = npp
    fmu[k, L.MUP_X : L.MUP_X + npp] = e.mu_pressure.w
    fmu[k, L.MUP_K : L.MUP_K + npp] = e.mu_pressure.mu
    npt = len(e.mu_temperature.w)
    fmu[k, L.MUT_N] = npt
    fmu[k, L.MUT_X : L.MUT_X + npt] = e.mu_temperature.w
    fmu[k, L.MUT_K : L.MUT_K + npt] = e.mu_temperature.mu


# the arrays a plant fault's component is re-packed into
REPACKED = ("eds_r", "mv_r", "cyl_r", "pump_r", "fint", "freal", "fmu")


@dataclass
class CausalArrays:
    """Everything the kernel (``causal_kernel.kernel_for``) reads besides the state and
    inputs, and what it was packed from (to re-pack a component whose fault switched).
    ``arrays`` by name are views into ``ops`` (the mode operators, L.OPS_ARRAYS) and
    ``model`` (L.KERNEL_ARRAYS), the buffers the kernel takes: a re-packed row is seen by the
    next call."""

    arrays: dict[str, np.ndarray]
    nodes: list[str]
    nc: int
    pl2: float
    circuit: Circuit
    net: Network
    h: float
    ops: Flat
    model: Flat
    structure: Structure  # what the kernel is compiled for (causal_specialise)

    def repack(self, comp: Eds | Mv | Cylinder | Pump | FrictionElement) -> bool:
        """Write this component's row again from its fields as they are now; whether any
        packed value changed."""
        ar, c = self.arrays, self.circuit
        before = {k: v.copy() for k, v in ar.items() if k in REPACKED}
        if isinstance(comp, Eds):
            ar["eds_r"][_index(c.eds, comp)] = eds_row(comp, self.h)
        elif isinstance(comp, Mv):
            ar["mv_r"][c.routing.mvs.index(comp.name)] = mv_row(comp)
        elif isinstance(comp, Cylinder):
            row = cylinder_row(comp, c.oil, c.routing.exhaust_diameter)
            ar["cyl_r"][_index(c.cylinders, comp)] = row
        elif isinstance(comp, Pump):
            ar["pump_r"][L.PUMP_SHARE] = comp.delivery  # one pump (checked when packed)
        else:
            k = _index(self.net.friction, comp)
            pack_friction(comp, k, ar["fint"], ar["freal"], ar["fmu"])
        return any(not np.array_equal(v, ar[k], equal_nan=True) for k, v in before.items())


def _index(items: Sequence[object], item: object) -> int:
    return next(i for i, x in enumerate(items) if x is item)


# every configuration's operators, by what they are computed from: the same gearbox in every
# variant of a sweep (about 0.5 s for 2^12 configurations). Shared, not copied: the kernel
# only reads them.
_MODES: Memo[Flat] = memo("mode_systems")


def _modes(net: Network) -> Flat:
    """The operators of every mode configuration (a bit mask of stuck elements), with the
    row of element k at nc + k; computed once per inertias, constraint rows and elements'
    shafts (all they depend on)."""
    ends = np.array([(e.a, e.b) for e in net.friction], dtype=np.int64).reshape(-1, 2)
    key = array_digest(net.J(), net.fixed_rows(), ends)
    return _MODES.get(key, lambda: _tabulate(net))


def _tabulate(net: Network) -> Flat:
    n, nf = net.n, len(net.friction)
    nc = len(net.constraints)
    m = nc + nf
    ncfg = 1 << nf
    A_all = np.zeros((ncfg, n, n))
    B_all = np.zeros((ncfg, m, n))
    P_all = np.zeros((ncfg, n, m))
    G_all = np.zeros((ncfg, m, n))
    for cfg in range(ncfg):
        stuck = tuple(k for k in range(nf) if cfg >> k & 1)
        try:
            sys = net.system(stuck)
        except SimulationError:
            # A configuration that leaves a massless shaft free cannot be stepped: if the
            # modes ever reach it, its NaN operators make the run fail its checks visibly.
            A_all[cfg] = np.nan
            continue
        rows = list(range(nc)) + [nc + k for k in stuck]
        A_all[cfg] = sys.A
        B_all[cfg, rows] = sys.B
        P_all[cfg][:, rows] = sys.P
        G_all[cfg, rows] = sys.G
    ops = flatten([A_all, B_all, P_all, G_all])  # in L.OPS_ARRAYS' order
    # shared by every plant of this gearbox (the memo): a write would change them all
    for a in (ops.floats, ops.ints, *ops.views):
        a.flags.writeable = False
    return ops


def _friction(circuit: Circuit, net: Network) -> dict[str, np.ndarray]:
    nf = len(net.friction)
    cyl_of = {c.element: i for i, c in enumerate(circuit.cylinders)}
    fint = np.zeros((nf, L.FI_WIDTH), dtype=np.int64)
    freal = np.zeros((nf, L.FR_WIDTH))
    fmu = np.zeros((nf, L.MU_WIDTH))
    for k, e in enumerate(net.friction):
        if len(e.mu_pos.w) > L.MU_POINTS:
            raise InputError(
                net.file, e.name, f"at most {L.MU_POINTS} points in a mu table (causal model)"
            )
        for key, most in (("mu_pressure", L.MUP_POINTS), ("mu_temperature", L.MUT_POINTS)):
            if len(getattr(e, key).w) > most:
                raise InputError(
                    net.file, f"{e.kind} {e.name!r}.{key}", f"at most {most} points (causal model)"
                )
        fint[k, L.FI_HEAT] = 1 if e.name in net.heated else 0
        sig = e.f_normalized
        if e.name in cyl_of:
            src, idx = L.SRC_CYLINDER, cyl_of[e.name]
        elif isinstance(sig, CosGrade):
            src, idx = L.SRC_ROLLING, 0  # rolling resistance: m·g·cos(grade)
        elif isinstance(sig, AxleLoad) and e.road is not None:
            src, idx = L.SRC_AXLE, 0  # a tyre: its axle's load
            if not (isinstance(e.road, InputRef) and e.road.name == "road/friction"):
                raise InputError(
                    net.file, f"tyre {e.name!r}.road",
                    "the causal model reads a tyre's road grip from the input road/friction",
                )  # fmt: skip
            fint[k, L.FI_TYRE] = 1
            freal[k, L.FR_SHARE], freal[k, L.FR_TRANSFER] = sig.share, sig.transfer
        elif isinstance(sig, InputRef) and sig.name == "brake":
            src, idx = L.SRC_BRAKE, 0  # the service brake pedal
        else:
            raise InputError(
                net.file,
                f"{e.kind} {e.name!r}.f_normalized",
                "the causal model drives normal forces from a cylinder, the brake pedal, the "
                "vehicle's rolling resistance or its tyres' axle load only",
            )
        fint[k, L.FI_A], fint[k, L.FI_B] = e.a, e.b
        fint[k, L.FI_SOURCE], fint[k, L.FI_SOURCE_INDEX] = src, idx
        pack_friction(e, k, fint, freal, fmu)
    return {"fint": fint, "freal": freal, "fmu": fmu}


def _constraints(net: Network) -> dict[str, np.ndarray]:
    """The gears and planetary sets: their rows, carriers and mesh losses."""
    nc = len(net.constraints)
    con_i = np.zeros((nc, L.CON_I_WIDTH), dtype=np.int64)
    con_r = np.zeros((nc, L.CON_R_WIDTH))
    for j, c in enumerate(net.constraints):
        con_i[j, L.CON_CARRIER], con_r[j, L.CON_LOSS] = c.carrier, c.loss
        con_i[j, L.CON_HEAT] = 1 if c.name in net.heated else 0
    con_g = np.ascontiguousarray(net.fixed_rows()).reshape(nc, net.n)
    return {"con_i": con_i, "con_r": con_r, "con_g": con_g}


def _loads(net: Network) -> dict[str, np.ndarray]:
    engines = [ld for ld in net.loads if isinstance(ld, Engine)]
    convs = [ld for ld in net.loads if isinstance(ld, TorqueConverter)]
    roads = [ld for ld in net.loads if isinstance(ld, RoadLoad)]
    sds = [ld for ld in net.loads if isinstance(ld, SpringDamper)]
    drags = [ld for ld in net.loads if isinstance(ld, Drag)]
    others = [
        ld
        for ld in net.loads
        if not isinstance(ld, Engine | TorqueConverter | RoadLoad | SpringDamper | Drag)
    ]
    if len(engines) != 1 or len(convs) != 1 or len(roads) != 1 or others:
        raise InputError(
            net.file,
            "loads",
            "the causal model needs one engine, one converter, one vehicle, spring-dampers and "
            "drags",
        )
    eng, conv, road = engines[0], convs[0], roads[0]
    eng_i, eng_r, eng_tab = engine_tables(eng)
    conv_tab = np.zeros((L.CONV_TAB_ROWS, TAB))
    conv_i = np.zeros(L.CONV_I_WIDTH, dtype=np.int64)
    conv_i[L.CONV_IMPELLER], conv_i[L.CONV_TURBINE] = conv.impeller, conv.turbine
    conv_i[L.CONV_HEAT] = 1 if conv.name in net.heated else 0
    conv_i[L.CONV_N_CAPACITY] = _curve_rows(conv.capacity, conv_tab, L.CONV_TAB_CAPACITY)
    conv_i[L.CONV_N_RATIO] = _curve_rows(conv.torque_ratio, conv_tab, L.CONV_TAB_RATIO)
    veh_i = np.zeros(L.VEH_I_WIDTH, dtype=np.int64)
    veh_i[L.VEH_SHAFT] = road.shaft
    veh_r = np.zeros(L.VEH_R_WIDTH)
    veh_r[L.VEH_MASS], veh_r[L.VEH_RADIUS] = road.mass, road.radius
    veh_r[L.VEH_CW_AREA], veh_r[L.VEH_RHO_AIR] = road.cw_area, road.rho_air
    sd_i = np.zeros((len(sds), L.SD_I_WIDTH), dtype=np.int64)
    sd_r = np.zeros((len(sds), L.SD_R_WIDTH))
    for j, sd in enumerate(sds):
        sd_i[j, L.SD_A], sd_i[j, L.SD_B] = sd.a, sd.b
        sd_r[j, L.SD_C], sd_r[j, L.SD_D], sd_r[j, L.SD_PHI_REL0] = sd.c, sd.d, sd.phi_rel0
    drag_i = np.array([[d.shaft, d.name in net.heated] for d in drags], dtype=np.int64).reshape(
        len(drags), L.DRAG_I_WIDTH
    )
    drag_r = np.array([[d.d1, d.d2] for d in drags], dtype=float).reshape(
        len(drags), L.DRAG_R_WIDTH
    )
    return {
        "drag_i": drag_i,
        "drag_r": drag_r,
        "eng_i": eng_i,
        "eng_r": eng_r,
        "eng_tab": eng_tab,
        "conv_i": conv_i,
        "conv_tab": conv_tab,
        "veh_i": veh_i,
        "veh_r": veh_r,
        "sd_i": sd_i,
        "sd_r": sd_r,
    }


def _pump(circuit: Circuit, net: Network, nix: dict[str, int]) -> dict[str, np.ndarray]:
    if len(circuit.pumps) != 1:
        raise InputError(circuit.file, "pump", "the causal model needs exactly one pump")
    pump = circuit.pumps[0]
    pump_i = np.zeros(L.PUMP_I_WIDTH, dtype=np.int64)
    pump_i[L.PUMP_SHAFT], pump_i[L.PUMP_NODE] = net.index[pump.shaft], nix[pump.out]
    oil = circuit.oil
    kcoef = oil.discharge_coefficient * math.sqrt(2.0 / oil.density)
    # The orifices that drain the pump's node to the sump (lube, converter feed): together
    # q = k_drain·sqrt(p). Orifices elsewhere are not part of the causal model.
    k_drain = sum(
        kcoef * math.pi * o.diameter**2 / 4.0
        for o in circuit.orifices
        if {o.a, o.b} == {pump.out, TANK}
    )
    # the most the line regulator asks for: a delivery that sustains it needs no root
    p_max = max((r.p_max for r in circuit.regulators if r.node == pump.out), default=math.inf)
    pump_r = np.zeros(L.PUMP_R_WIDTH)
    pump_r[L.PUMP_TORQUE] = pump.torque_per_pa
    pump_r[L.PUMP_DISPLACEMENT] = pump.flow_per_rad
    pump_r[L.PUMP_LEAKAGE], pump_r[L.PUMP_LEAK_REF] = pump.gap_leakage, pump.leakage
    pump_r[L.PUMP_SHARE] = pump.delivery
    pump_r[L.PUMP_K_DRAIN] = k_drain
    pump_r[L.PUMP_Q_DRAIN_MAX] = k_drain * math.sqrt(p_max)
    pump_r[L.PUMP_P_MAX] = p_max
    return {"pump_i": pump_i, "pump_r": pump_r}


def _valves(circuit: Circuit, nix: dict[str, int]) -> dict[str, np.ndarray]:
    """Valve operations in causal order: each reads what is computed before it in the step.
    EDS (on the pilot supply of the previous step, the one lag that the loop line -> pilot
    supply -> EDS1 -> line needs), then the regulators, the fixed and the piloted valves."""
    rows: list[tuple[np.ndarray, np.ndarray]] = []

    def op(kind: int, out: str, supply: str | None, pilot: str | None) -> np.ndarray:
        i = np.full(L.OP_I_WIDTH, -1, dtype=np.int64)
        i[L.OP_KIND], i[L.OP_OUT] = kind, nix[out]
        if supply is not None:
            i[L.OP_SUPPLY] = nix[supply]
        if pilot is not None:
            i[L.OP_PILOT] = nix[pilot]
        r = np.zeros(L.OP_R_WIDTH)
        rows.append((i, r))
        return r

    for k, eds in enumerate(circuit.eds):
        op(L.OP_EDS, eds.out, eds.supply, None)[L.OPR_EDS] = k
    kcoef = circuit.oil.discharge_coefficient * math.sqrt(2.0 / circuit.oil.density)
    for reg in circuit.regulators:
        r = op(L.OP_REGULATOR, reg.node, None, reg.pilot)
        r[L.OPR_P0], r[L.OPR_GAIN], r[L.OPR_P_MAX] = reg.p0, reg.gain, reg.p_max
        r[L.OPR_K_SPILL], r[L.OPR_BAND] = kcoef * reg.area_max, reg.band
    for v in circuit.valves:
        if v.pilot is None:
            op(L.OP_REDUCING, v.out, v.supply, None)[L.OPR_SET] = v.set
    for v in circuit.valves:
        if v.pilot is not None:
            r = op(L.OP_PILOTED, v.out, v.supply, v.pilot)
            r[L.OPR_GAIN], r[L.OPR_OFFSET] = v.gain, v.offset
    n = len(rows)
    return {
        "ops_i": np.array([i for i, _ in rows], dtype=np.int64).reshape(n, L.OP_I_WIDTH),
        "ops_r": np.array([r for _, r in rows], dtype=float).reshape(n, L.OP_R_WIDTH),
    }


def _routing(circuit: Circuit, nix: dict[str, int]) -> np.ndarray:
    nmv, ncyl = len(circuit.routing.mvs), len(circuit.cylinders)
    route = -np.ones((L.ROUTE_BY_MVS + (1 << nmv), ncyl), dtype=np.int64)
    cname = {cyl.name: c for c, cyl in enumerate(circuit.cylinders)}
    for si, sel in enumerate(L.ROUTE_FIXED):
        for cyl_name, ch in circuit.routing.fixed[sel].items():
            route[si, cname[cyl_name]] = nix[ch]
    for bits, table in circuit.routing.by_mvs.items():
        key = int("".join(map(str, bits)), 2)
        for cyl_name, ch in table.items():
            route[L.ROUTE_BY_MVS + key, cname[cyl_name]] = nix[ch]
    return route


def pack(circuit: Circuit, net: Network, h: float) -> CausalArrays:
    """Pack the circuit and the drivetrain for the compiled step with step h (s)."""
    nf = len(net.friction)
    if nf > MAX_ELEMENTS:
        raise InputError(
            net.file, "friction", f"the causal model handles at most {MAX_ELEMENTS} elements"
        )
    ops = _modes(net)
    nodes = list(circuit.volumes)
    nix = {name: i for i, name in enumerate(nodes)}
    ncyl = len(circuit.cylinders)
    cyl_i = np.zeros((ncyl, L.CYL_I_WIDTH), dtype=np.int64)
    cyl_r = np.zeros((ncyl, L.CYL_R_WIDTH))
    for c, cyl in enumerate(circuit.cylinders):
        cf = cyl.centrifugal
        on = cf is not None and cf.enabled
        cyl_i[c, L.CYL_FEED] = nix[cyl.feed] if cyl.feed else -1
        cyl_i[c, L.CYL_CF_SHAFT] = net.index[cf.shaft] if on and cf is not None else -1
        cyl_r[c] = cylinder_row(cyl, circuit.oil, circuit.routing.exhaust_diameter)
    mvs = {m.name: m for m in circuit.mvs}
    mv_r = np.zeros((len(circuit.routing.mvs), L.MV_R_WIDTH))
    for j, name in enumerate(circuit.routing.mvs):
        mv_r[j] = mv_row(mvs[name])
    packed = {
        **_friction(circuit, net),
        **_loads(net),
        **_pump(circuit, net, nix),
        **_valves(circuit, nix),
        "eds_r": np.array([eds_row(d, h) for d in circuit.eds]).reshape(
            len(circuit.eds), L.EDS_WIDTH
        ),
        "cyl_i": cyl_i,
        "cyl_r": cyl_r,
        "route": _routing(circuit, nix),
        "mv_r": mv_r,
        **_constraints(net),
        "therm_r": _thermal(circuit),
        "gear_r": gear_codes(net, gearbox_of(net)),
    }
    model = flatten([packed[name] for name in L.KERNEL_ARRAYS])
    arrays = dict(zip(L.OPS_ARRAYS, ops.views, strict=True))
    arrays |= dict(zip(L.KERNEL_ARRAYS, model.views, strict=True))
    nc = len(net.constraints)
    for name in L.FIXED_ARRAYS:  # compiled into the kernel: a write here would not reach it
        arrays[name].flags.writeable = False
    structure = structure_of(arrays, len(nodes), nc)
    return CausalArrays(
        arrays, nodes, nc, circuit.oil.p_laminar**2, circuit, net, h, ops, model, structure
    )


# K the oil's temperature moves before the kernel sets what depends on it again (viscosity
# ratios of 1e-3 at -20 °C, far less warm)
VISC_BAND_K = 0.01


def _thermal(circuit: Circuit) -> np.ndarray:
    th, w = circuit.thermal, circuit.oil.walther
    row = np.zeros(L.THERM_WIDTH)
    if th is not None:
        row[L.THERM_ON], row[L.THERM_C] = 1.0, th.heat_capacity
        row[L.THERM_G], row[L.THERM_COOLANT] = th.cooler_conductance, th.coolant_c
    else:
        row[L.THERM_C] = 1.0
    if th is not None and w is not None:
        row[L.VISC_ON] = 1.0
        row[L.VISC_A], row[L.VISC_B] = w.constants
        row[L.VISC_NU_REF], row[L.VISC_BAND] = w.nu_ref, VISC_BAND_K
    return row


def output_columns(pk: CausalArrays) -> tuple[dict[str, int], int]:
    """The column of each named output in a row that the kernel records, and the width."""
    circuit, net = pk.circuit, pk.net
    nodes, cyl, shafts, mvs, _, constraints, width = L.out_columns(
        len(pk.nodes), len(circuit.cylinders), net.n, len(circuit.routing.mvs),
        len(net.friction), pk.nc,
    )  # fmt: skip
    col: dict[str, int] = {}
    for i, name in enumerate(pk.nodes):
        col[f"p/{name}"] = nodes + i
    for c, cylinder in enumerate(circuit.cylinders):
        col[f"p/{cylinder.name}"] = cyl + L.OUT_CYL_WIDTH * c + L.OUT_CYL_P
        col[f"x/{cylinder.name}"] = cyl + L.OUT_CYL_WIDTH * c + L.OUT_CYL_X
    for name, i in net.index.items():  # every name of a shaft, joined ones too
        col[f"w/{name}"] = shafts + L.OUT_SHAFT_WIDTH * i + L.OUT_SHAFT_W
    for j, name in enumerate(circuit.routing.mvs):
        col[f"pos/{name}"] = mvs + j
    col["T/oil"] = constraints + pk.nc + L.OUT_OIL
    return col, width


def drivetrain_outputs(
    pk: CausalArrays, out: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Speeds, accelerations, modes, element torques, constraint torques and gear/actual of
    the rows ``out`` that the kernel recorded: views of ``out`` (the modes as the floats
    recorded)."""
    n, nf = pk.net.n, len(pk.net.friction)
    _, _, shafts, _, elements, constraints, _ = L.out_columns(
        len(pk.nodes), len(pk.circuit.cylinders), n, len(pk.circuit.routing.mvs), nf, pk.nc
    )
    sw, ew = L.OUT_SHAFT_WIDTH, L.OUT_ELEMENT_WIDTH
    w = out[:, shafts + L.OUT_SHAFT_W : shafts + sw * n : sw]
    a = out[:, shafts + L.OUT_SHAFT_A : shafts + sw * n : sw]
    modes = out[:, elements + L.OUT_ELEMENT_MODE : elements + ew * nf : ew]
    tau = out[:, elements + L.OUT_ELEMENT_TAU : elements + ew * nf : ew]
    gear = out[:, constraints + pk.nc + L.OUT_GEAR]
    return w, a, modes, tau, out[:, constraints : constraints + pk.nc], gear


def initial_modes(net: Network, w: Vector) -> np.ndarray:
    modes = np.zeros(len(net.friction), dtype=np.int64)
    wl = w.tolist()
    for k, e in enumerate(net.friction):
        wr = e.w_rel(wl)
        modes[k] = FORWARD if wr > 0.0 else (BACKWARD if wr < 0.0 and not e.one_way else STUCK)
    return modes


def sample_inputs(act: Actuation, signals: dict[str, Signal], ts: np.ndarray) -> np.ndarray:
    """The kernel's input rows at the instants ts (L.IN_* columns, the EDS currents, the MV
    commands), written column by column into one array (causal_inputs)."""
    sigs = [signals[name] for name in INPUT_COLUMNS]
    sigs += list(act.eds)
    sigs += [act.mv[name].command for name in act.circuit.routing.mvs]
    return sample_columns(sigs, ts)
