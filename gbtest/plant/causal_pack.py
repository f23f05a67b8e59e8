"""Causal formulation: the circuit and drivetrain packed into arrays for the compiled step.

The same circuit file and drivetrain network as the acausal formulation; see
``causal_kernel.py`` for the equations. What is packed here, and how:

* mode systems: for every set of stuck friction elements (a bit mask), the operators of the
  network's saddle-point solve, with the row of element k at ``nc + k``;
* valve operations in evaluation order (each reads values computed before it in the step,
  the causal chain supply -> pilot -> EDS -> channels);
* cylinders, routing tables by selector and MV bits, MV valve trajectories as kinks;
* the plant faults (``gbtest.plant.PLANT_FAULTS``) as values in these arrays, neutral when
  packed: the plant rewrites the entries of a component when a fault on it switches.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gbtest.errors import InputError, SimulationError
from gbtest.hydraulics.actuation import Actuation
from gbtest.hydraulics.circuit import TANK, Circuit, Eds
from gbtest.mechanics.converter import TorqueConverter
from gbtest.mechanics.engine import Engine
from gbtest.mechanics.friction import BACKWARD, FORWARD, OWC_EPS0, STUCK, FrictionElement
from gbtest.mechanics.loads import SpringDamper
from gbtest.mechanics.network import Network, Vector
from gbtest.mechanics.vehicle import CosGrade, RoadLoad
from gbtest.signals import InputRef, Signal
from gbtest.tables import Curve

TAB = 32
MAX_ELEMENTS = 12  # 2^12 mode configurations are precomputed
INPUT_COLUMNS = ("pedal", "T/request", "brake", "road/grade", "selector")


def _curve_rows(c: Curve, tab: Vector, row: int) -> int:
    if len(c.x) > TAB:
        raise InputError("", "curve", f"at most {TAB} points in a table of the causal model")
    tab[row, : len(c.x)] = c.x
    tab[row + 1, : len(c.y)] = c.y
    return len(c.x)


def eds_decay(h: float, tau: float) -> float:
    """Decay of an EDS set-point lag over one step h (s) with time constant tau (s)."""
    return math.exp(-h / tau)


def eds_row(d: Eds, h: float) -> list[float]:
    """An EDS as the kernel reads it: rising, i_low, i_high, p_max, decay per step and the
    output pressure (Pa) at which a stuck spool holds (NaN: free)."""
    return [1.0 if d.rising else 0.0, d.i_low, d.i_high, d.p_max, eds_decay(h, d.tau), math.nan]


def pack_friction(
    e: FrictionElement, k: int, fint: np.ndarray, freal: np.ndarray, fmu: np.ndarray
) -> None:
    """Row k of the friction arrays from element e as it is now (its faults included): a
    failed freewheel is a plain brake, a mu_factor scales the mu table."""
    fint[k, 2] = 1 if e.one_way else 0
    low = OWC_EPS0 * e.mu_pos(0.0) * e.cgeo * e.fn_max  # the freewheel's, not the lining's
    peak = max(e.peak, 1.0 + OWC_EPS0) if e.one_way else e.peak
    freal[k] = (e.cgeo, peak, e.fn_max, low)
    fmu[k, 0] = len(e.mu_pos.w)
    fmu[k, 1 : 1 + len(e.mu_pos.w)] = e.mu_pos.w
    fmu[k, 9 : 9 + len(e.mu_pos.mu)] = [e.mu_factor * mu for mu in e.mu_pos.mu]


@dataclass
class CausalArrays:
    """Everything ``run_steps`` reads besides the state and inputs."""

    arrays: dict[str, np.ndarray]
    nodes: list[str]
    nc: int
    pl2: float


def pack(circuit: Circuit, net: Network, h: float) -> CausalArrays:
    """Pack the circuit and the drivetrain for the compiled step with step h (s)."""
    n, nf = net.n, len(net.friction)
    nc = len(net.constraints)
    if nf > MAX_ELEMENTS:
        raise InputError(
            net.file, "friction", f"the causal model handles at most {MAX_ELEMENTS} elements"
        )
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

    cyl_of = {c.element: i for i, c in enumerate(circuit.cylinders)}
    fint = np.zeros((nf, 5), dtype=np.int64)
    freal = np.zeros((nf, 4))
    fmu = np.zeros((nf, 17))
    for k, e in enumerate(net.friction):
        if len(e.mu_pos.w) > 8:
            raise InputError(net.file, e.name, "at most 8 points in a mu table (causal model)")
        sig = e.f_normalized
        if e.name in cyl_of:
            src, idx = 0, cyl_of[e.name]
        elif isinstance(sig, CosGrade):
            src, idx = 2, 0  # rolling resistance: m·g·cos(grade)
        elif isinstance(sig, InputRef) and sig.name == "brake":
            src, idx = 1, 0  # the service brake pedal
        else:
            raise InputError(
                net.file,
                f"{e.kind} {e.name!r}.f_normalized",
                "the causal model drives normal forces from a cylinder, the brake pedal or the "
                "vehicle's rolling resistance only",
            )
        fint[k] = (e.a, e.b, 0, src, idx)
        pack_friction(e, k, fint, freal, fmu)

    engines = [ld for ld in net.loads if isinstance(ld, Engine)]
    convs = [ld for ld in net.loads if isinstance(ld, TorqueConverter)]
    roads = [ld for ld in net.loads if isinstance(ld, RoadLoad)]
    sds = [ld for ld in net.loads if isinstance(ld, SpringDamper)]
    others = [
        ld
        for ld in net.loads
        if not isinstance(ld, Engine | TorqueConverter | RoadLoad | SpringDamper)
    ]
    if len(engines) != 1 or len(convs) != 1 or len(roads) != 1 or others:
        raise InputError(
            net.file,
            "loads",
            "the causal model needs one engine, one converter, one vehicle and spring-dampers",
        )
    eng, conv, road = engines[0], convs[0], roads[0]
    eng_tab = np.zeros((6, TAB))
    eng_i = np.array(
        [
            eng.shaft,
            _curve_rows(eng.full_load, eng_tab, 0),
            _curve_rows(eng.drag, eng_tab, 2),
            _curve_rows(eng.pedal_map, eng_tab, 4),
        ],
        dtype=np.int64,
    )
    eng_r = np.array([eng.w_idle, eng.k_idle, eng.w_stall])
    conv_tab = np.zeros((4, TAB))
    conv_i = np.array(
        [
            conv.impeller,
            conv.turbine,
            _curve_rows(conv.capacity, conv_tab, 0),
            _curve_rows(conv.torque_ratio, conv_tab, 2),
        ],
        dtype=np.int64,
    )
    veh_i = np.array([road.shaft], dtype=np.int64)
    veh_r = np.array([road.mass, road.radius, road.cw_area, road.rho_air])
    sd_i = np.array([[s.a, s.b] for s in sds], dtype=np.int64).reshape(len(sds), 2)
    sd_r = np.array([[s.c, s.d, s.phi_rel0] for s in sds], dtype=float).reshape(len(sds), 3)

    nodes = list(circuit.volumes)
    nix = {name: i for i, name in enumerate(nodes)}
    if len(circuit.pumps) != 1:
        raise InputError(circuit.file, "pump", "the causal model needs exactly one pump")
    pump = circuit.pumps[0]
    pump_i = np.array([net.index[pump.shaft], nix[pump.out]], dtype=np.int64)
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
    pump_r = np.array(
        [
            pump.displacement / (2.0 * math.pi) / pump.efficiency_hm,  # N·m of drive per Pa
            pump.displacement / (2.0 * math.pi),  # m³/rad geometric flow
            pump.leakage,  # m³/(s·Pa)
            1.0,  # delivered share (fault pump_delivery)
            k_drain,  # m³/(s·Pa^0.5)
            k_drain * math.sqrt(p_max),  # m³/s drained at p_max
            p_max,  # Pa
        ]
    )

    # Valve operations in causal order: each reads what is computed before it in the step.
    # EDS (on the pilot supply of the previous step, the one lag that the loop line -> pilot
    # supply -> EDS1 -> line needs), then the regulators, the fixed and the piloted valves.
    eds_index = {e.name: k for k, e in enumerate(circuit.eds)}
    ops_i: list[list[int]] = []
    ops_r: list[list[float]] = []
    for eds in circuit.eds:
        ops_i.append([3, nix[eds.out], nix[eds.supply], -1])
        ops_r.append([0.0, 0.0, 0.0, float(eds_index[eds.name])])
    for r in circuit.regulators:
        ops_i.append([0, nix[r.node], -1, nix[r.pilot]])
        ops_r.append([r.p0, r.gain, r.p_max, 0.0])
    for v in circuit.valves:
        if v.pilot is None:
            ops_i.append([1, nix[v.out], nix[v.supply], -1])
            ops_r.append([v.set, 0.0, 0.0, 0.0])
    for v in circuit.valves:
        if v.pilot is not None:
            ops_i.append([2, nix[v.out], nix[v.supply], nix[v.pilot]])
            ops_r.append([0.0, v.gain, v.offset, 0.0])
    eds_r = np.array([eds_row(d, h) for d in circuit.eds])
    ex_area = math.pi * circuit.routing.exhaust_diameter**2 / 4.0
    ncyl = len(circuit.cylinders)
    cyl_i = np.zeros((ncyl, 2), dtype=np.int64)
    cyl_r = np.zeros((ncyl, 9))
    for c, cyl in enumerate(circuit.cylinders):
        cf = cyl.centrifugal
        on = cf is not None and cf.enabled
        cyl_i[c] = (
            nix[cyl.feed] if cyl.feed else -1,
            net.index[cf.shaft] if on and cf is not None else -1,
        )
        cfc = 0.5 * oil.density * (cf.r_outer**2 - cf.r_inner**2) if on and cf else 0.0
        cyl_r[c] = (
            cyl.area,
            cyl.spring_preload,
            cyl.spring_rate,
            cyl.stroke,
            cyl.pack_stiffness,
            cyl.leakage,
            kcoef * math.pi * cyl.feed_diameter**2 / 4.0,
            cfc,
            kcoef * ex_area,
        )
    nmv = len(circuit.routing.mvs)
    route = -np.ones((4 + (1 << nmv), ncyl), dtype=np.int64)
    cname = {cyl.name: c for c, cyl in enumerate(circuit.cylinders)}
    for si, sel in enumerate(("P", "R", "N")):
        for cyl_name, ch in circuit.routing.fixed[sel].items():
            route[si, cname[cyl_name]] = nix[ch]
    for bits, table in circuit.routing.by_mvs.items():
        key = int("".join(map(str, bits)), 2)
        for cyl_name, ch in table.items():
            route[4 + key, cname[cyl_name]] = nix[ch]
    arrays = {
        "A_all": A_all,
        "B_all": B_all,
        "P_all": P_all,
        "G_all": G_all,
        "fint": fint,
        "freal": freal,
        "fmu": fmu,
        "eng_i": eng_i,
        "eng_r": eng_r,
        "eng_tab": eng_tab,
        "conv_i": conv_i,
        "conv_tab": conv_tab,
        "veh_i": veh_i,
        "veh_r": veh_r,
        "sd_i": sd_i,
        "sd_r": sd_r,
        "pump_i": pump_i,
        "pump_r": pump_r,
        "ops_i": np.array(ops_i, dtype=np.int64),
        "ops_r": np.array(ops_r, dtype=float),
        "eds_r": eds_r,
        "cyl_i": cyl_i,
        "cyl_r": cyl_r,
        "route": route,
    }
    return CausalArrays(arrays, nodes, nc, oil.p_laminar**2)


def initial_modes(net: Network, w: Vector) -> np.ndarray:
    modes = np.zeros(len(net.friction), dtype=np.int64)
    wl = w.tolist()
    for k, e in enumerate(net.friction):
        wr = e.w_rel(wl)
        modes[k] = FORWARD if wr > 0.0 else (BACKWARD if wr < 0.0 and not e.one_way else STUCK)
    return modes


def sample_inputs(act: Actuation, signals: dict[str, Signal], ts: np.ndarray) -> np.ndarray:
    cols = [signals[name].sample(ts) for name in INPUT_COLUMNS]
    cols += [sig.sample(ts) for sig in act.eds]
    cols += [act.mv[name].command.sample(ts) for name in act.circuit.routing.mvs]
    return np.ascontiguousarray(np.column_stack(cols))
