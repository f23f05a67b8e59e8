"""The causal real-time step, compiled with numba (``cache=True``: a second run compiles nothing).

One fixed step h of plant = hydraulics then mechanics:

* every valve's output pressure follows from its command and its supply (fixed causality):
  EDS set point with a first-order lag, limited by the pilot supply; line pressure from EDS1;
  channel pressures from their EDS, limited by line pressure; nothing depends on the flow
  drawn downstream, except that the line holds no more than the pump's delivery sustains
  through the drains and the cylinder seals (quasi-static flow balance at the line node);
* each cylinder is one state, the piston position x; the chamber pressure follows from the
  force balance of the massless piston, p(x) = (F0 + k·x + F_pack(x))/A − p_cf, and the feed
  flow through the orifice from its source moves the piston. That loop is stiff at pack
  contact, so it is updated point-implicitly in closed form: x += h·f/(1 − h·f');
* the drivetrain is stepped semi-implicitly (speeds, then angles) in the current mode
  configuration, whose solution operators are precomputed for every set of stuck elements;
  sliding elements whose slip would cross zero within the step stick, stuck elements whose
  torque exceeds their capacity break away, and the speeds are projected onto the
  constraints when the configuration changes.

Each component's equations are its own (``@equation`` beside its parameters, in ``mechanics/``
and ``hydraulics/``), called here compiled; what is left here is how the causal formulation
connects them. All arrays are packed by ``causal_pack.py``; their columns are named in
``causal_layout.py``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from gbtest.hydraulics.circuit import (
    EDGE_SMOOTHING,
    centrifugal_pressure,
    eds_setpoint,
    laminar_leakage,
    pack_force,
    piloted_setpoint,
    piston_load,
    pump_flow,
    pump_torque,
    regulator_droop,
    regulator_setpoint,
    thermal_rate,
)
from gbtest.hydraulics.oil import orifice_flow, passage_flow
from gbtest.hydraulics.viscosity import walther_viscosity
from gbtest.mechanics.converter import converter_torques
from gbtest.mechanics.engine import engine_torque, road_cap
from gbtest.mechanics.friction import (
    BACKWARD,
    FORWARD,
    FREE,
    STUCK,
    effective_mu,
    engaging_mode,
    film_drag,
    held_linear,
    holding_capacity,
    mu_linear,
    sliding_torque,
    viscous_drag,
)
from gbtest.mechanics.loads import drag_torque, spring_damper_torque
from gbtest.mechanics.mesh import mesh_loss
from gbtest.mechanics.vehicle import road_load_at
from gbtest.plant import causal_layout as L
from gbtest.plant import flat
from gbtest.plant.causal_layout import out_columns
from gbtest.plant.causal_specialise import Structure, specialise
from gbtest.plant.flat import view1, view2, view3

# The gearbox's structure (L.SIZES, L.FIXED_ARRAYS), bound for each gearbox when its kernel is
# compiled (causal_specialise): this module's _steps is the code, compiled only as those twins.
SIZES: tuple[int, ...] = (0,) * len(L.SIZES)
FIXED: tuple[np.ndarray, ...] = ()

# The hydraulic stages below are inlined into the step (numba IR): called, a helper costs the
# reference counts of its array arguments. The drivetrain's part (normal forces, loads, the
# stick/slip iteration, the recording) is written out in the loop, calling the components'
# equations: factored into inlined helpers too, the step measured up to 1.7 times slower (so
# many inlined bodies in one loop compile to worse code), at the same results bit for bit.


@njit(inline="always", error_model="numpy")
def _mu(fmu: np.ndarray, k: int, w_rel: float) -> float:
    """Element k's friction coefficient at slip w_rel, from its packed mu table (``fmu``
    flat: indexing it makes no views, whose reference counts would cost in this loop)."""
    row = k * L.MU_WIDTH
    n = int(fmu[row + L.MU_N])
    return mu_linear(fmu, fmu, row + L.MU_W, row + L.MU_MU, n, w_rel)


@njit(inline="always", error_model="numpy")
def _mu_of(
    fmu: np.ndarray, fint: np.ndarray, freal: np.ndarray, kmu: np.ndarray, k: int,
    w_rel: float, direction: float, road: float,
) -> float:  # fmt: skip
    """Element k's coefficient at slip w_rel for a torque of this sign: a tyre's with its road
    and load transfer (effective_mu), anything else's as its table gives it, times kmu[k]
    (its fault's factor, the oil temperature's and its face pressure's)."""
    mu = _mu(fmu, k, w_rel) * float(kmu[k])
    if fint[k, L.FI_TYRE] == 1:
        return effective_mu(mu, road, freal[k, L.FR_TRANSFER], direction)
    return mu


@njit(inline="always", error_model="numpy")
def _mu_scale(fmu: np.ndarray, freal: np.ndarray, k: int, fn: float) -> float:
    """FR_MU_K times the mu_pressure factor at this normal force, held at the table's ends."""
    row = k * L.MU_WIDTH
    n = int(fmu[row + L.MUP_N])
    if n == 1:
        return float(freal[k, L.FR_MU_K] * fmu[row + L.MUP_K])
    x0, x1 = fmu[row + L.MUP_X], fmu[row + L.MUP_X + n - 1]
    x = min(max(fn / freal[k, L.FR_FN_MAX], x0), x1)
    return float(freal[k, L.FR_MU_K]) * mu_linear(fmu, fmu, row + L.MUP_X, row + L.MUP_K, n, x)


@njit(inline="always")
def _tick(clock: np.ndarray, part: int) -> None:
    """Charge the time since the last tick to this part of the step: nothing here (and
    nothing compiled); the profiled build (causal_profile.py) swaps in a clock."""


# Called, not inlined, and only when the temperature has moved: inlined into the step with an
# early return of its own (and mu_linear inlined into it), numba compiled the temperature
# table's interpolation one segment off. tests/unit/hydraulics/test_thermal.py holds the
# packed values to set_oil_temperature's bit for bit.
@njit(error_model="numpy")
def _follow_oil(
    oil: np.ndarray, therm_r: np.ndarray, cyl_r: np.ndarray, pump_r: np.ndarray,
    freal: np.ndarray, fmu: np.ndarray,
) -> None:  # fmt: skip
    """What depends on the oil's temperature, set again for the temperature now
    (hydraulics.thermal.set_oil_temperature, in the packed arrays): the seals' and the pump's
    leakage (laminar_leakage), the feed passages' resistance by nu, the films' drag
    (viscous_drag), mu by its temperature table (r = nu / nu_ref)."""
    temp = oil[L.OIL_T]
    oil[L.OIL_APPLIED] = temp
    ratio = 1.0
    if therm_r[L.VISC_ON] > 0.5:
        nu = walther_viscosity(therm_r[L.VISC_A], therm_r[L.VISC_B], temp)  # mm²/s
        ratio = nu / therm_r[L.VISC_NU_REF]
        for c in range(cyl_r.shape[0]):
            cyl_r[c, L.CYL_LEAK] = laminar_leakage(
                cyl_r[c, L.CYL_LEAK_REF], ratio, cyl_r[c, L.CYL_LEAK_EXTRA]
            )
            cyl_r[c, L.CYL_R_LAM] = cyl_r[c, L.CYL_R_PER_NU] * (nu * 1e-6)
        pump_r[L.PUMP_LEAKAGE] = laminar_leakage(pump_r[L.PUMP_LEAK_REF], ratio, 0.0)
    for k in range(freal.shape[0]):
        if freal[k, L.FR_DRAG_REF] != 0.0:
            freal[k, L.FR_DRAG], freal[k, L.FR_DRAG_MAX] = viscous_drag(
                freal[k, L.FR_DRAG_REF], freal[k, L.FR_DRAG_MAX_REF], ratio
            )
        base = k * L.MU_WIDTH
        npt = int(fmu[base + L.MUT_N])
        k_t = held_linear(fmu, fmu, base + L.MUT_X, base + L.MUT_K, npt, temp)
        freal[k, L.FR_MU_K] = freal[k, L.FR_MU_FAULT] * k_t


@njit(inline="always", error_model="numpy")
def _line_flows(
    pump_r: np.ndarray, w_pump: float, q_seal: float, p_line: float, p_laminar: float
) -> tuple[float, float, float]:
    """The line node's quasi-static flow balance: what the pump delivers (m³/s), and the
    conductance (m³/(s·Pa)) and orifice coefficient (m³/(s·Pa^0.5)) of what leaves it.

    The pump delivers share·(D/2π·w − L_pump·p); it leaves through the drains, k_drain·√p
    (the laminar part of the orifice law is left out: p ≫ p_laminar), and the cylinder
    seals, as a conductance on the line, g_seal = Σ L_c·p_c / p_line at the last step:
    linearly implicit, so that a leaking cylinder that draws more as the line rises cannot
    make it oscillate from step to step (the loop gain stays below 1). What is left is the
    regulator's spill, q_pump − a·p − k_drain·√p.
    """
    share = pump_r[L.PUMP_SHARE]
    q_pump = pump_flow(share, pump_r[L.PUMP_DISPLACEMENT], w_pump)
    a_l = share * pump_r[L.PUMP_LEAKAGE] + q_seal / max(p_line, p_laminar)
    return q_pump, a_l, pump_r[L.PUMP_K_DRAIN]


@njit(inline="always", error_model="numpy")
def _line_limit(pump_r: np.ndarray, q_pump: float, a_l: float, k_d: float) -> float:
    """The most line pressure the pump's delivery sustains (Pa): the root p_sus of
    q_pump = a·p + k_drain·√p, where the regulator spills nothing."""
    if q_pump >= a_l * pump_r[L.PUMP_P_MAX] + pump_r[L.PUMP_Q_DRAIN_MAX]:
        return math.inf  # it sustains even the regulator's maximum (the common case)
    if q_pump <= 0.0:
        return 0.0
    # √p = 2q/(k + sqrt(k² + 4aq)): the root of a·s² + k·s = q without cancellation
    den = k_d + math.sqrt(k_d * k_d + 4.0 * a_l * q_pump)
    return (2.0 * q_pump / den) ** 2 if den > 0.0 else math.inf


@njit(inline="always", error_model="numpy")
def _regulated_line(
    p_set: float, q_pump: float, a_l: float, k_d: float, p_sus: float, k_spill: float,
    band: float,
) -> float:  # fmt: skip
    """The line pressure where the regulator's spill edge passes what the line does not
    take (regulator_droop). Its edge is closed half a band below the set point, so the line
    is no lower than that unless the pump cannot hold it there (p_sus): then the line is at
    p_sus, the regulator shut."""
    if p_sus <= p_set - 0.5 * band:
        return p_sus
    return min(regulator_droop(p_set, q_pump, a_l, k_d, k_spill, band, EDGE_SMOOTHING), p_sus)


@njit(inline="always", error_model="numpy")
def _eds_lags(
    inputs: np.ndarray, step: int, ne: int, eds_r: np.ndarray, pcmd: np.ndarray,
    last: np.ndarray,
) -> None:  # fmt: skip
    """The EDS set points' lags (first order, exact over the step), but an EDS whose current
    is the last step's and whose set point has reached its target (``last[k]``: current,
    target) is not worked out again: the lag would give target + 0.0 (the same value)."""
    for k in range(ne):
        i = inputs[step, L.IN_EDS + k]
        if i == last[k, 0] and pcmd[k] == last[k, 1]:
            pcmd[k] = pcmd[k] + 0.0
            continue
        target = eds_setpoint(
            i, eds_r[k, L.EDS_I_LOW], eds_r[k, L.EDS_I_HIGH], eds_r[k, L.EDS_P_MAX],
            eds_r[k, L.EDS_RISING] > 0.5,
        )  # fmt: skip
        pcmd[k] = target + (pcmd[k] - target) * eds_r[k, L.EDS_DECAY]  # the lag, exact
        last[k, 0], last[k, 1] = i, target


@njit(inline="always", error_model="numpy")
def _valve_ops(
    eds_r: np.ndarray,
    ops_i: np.ndarray,
    ops_r: np.ndarray,
    pcmd: np.ndarray,
    pnode: np.ndarray,
    line: int,
    line_flows: tuple[float, float, float, float],  # q_pump, a, k_drain, p_sus
) -> None:
    """Every valve's output pressure from its command and its supply, in causal order (the
    EDS set points stepped by _eds_lags); the line regulator's with its droop at the flow it
    spills (regulator_droop)."""
    for o in range(ops_i.shape[0]):
        kind, node = ops_i[o, L.OP_KIND], ops_i[o, L.OP_OUT]
        sup, pil = ops_i[o, L.OP_SUPPLY], ops_i[o, L.OP_PILOT]
        if kind == L.OP_REGULATOR:
            pnode[node] = regulator_setpoint(
                pnode[pil], ops_r[o, L.OPR_P0], ops_r[o, L.OPR_GAIN], ops_r[o, L.OPR_P_MAX]
            )
            if node == line:
                q_pump, a_l, k_d, p_sus = line_flows
                pnode[node] = _regulated_line(
                    pnode[node], q_pump, a_l, k_d, p_sus, ops_r[o, L.OPR_K_SPILL],
                    ops_r[o, L.OPR_BAND],
                )  # fmt: skip
        elif kind == L.OP_REDUCING:  # fixed set point
            pnode[node] = min(ops_r[o, L.OPR_SET], pnode[sup])
        elif kind == L.OP_PILOTED:
            p_set = piloted_setpoint(pnode[pil], ops_r[o, L.OPR_GAIN], ops_r[o, L.OPR_OFFSET])
            pnode[node] = min(max(p_set, 0.0), pnode[sup])
        else:  # EDS: lagged set point (or where a stuck spool holds), limited by its supply
            ke = int(ops_r[o, L.OPR_EDS])
            stuck = eds_r[ke, L.EDS_STUCK]
            p_set = pcmd[ke] if math.isnan(stuck) else stuck
            pnode[node] = min(max(p_set, 0.0), pnode[sup])


@njit(inline="always", error_model="numpy")
def _shift_valves(
    t: float,
    h: float,
    inputs: np.ndarray,
    step: int,
    col: int,  # the first MV command's column
    nmv: int,
    mv_r: np.ndarray,
    mv_s: np.ndarray,
    mpos: np.ndarray,
) -> bool:
    """Move the MV valves (dead time after a command change, then a linear travel); whether
    the positions the routing reads this step (``mpos``) are those of the last step."""
    same = True
    for j in range(nmv):
        cmd = 1.0 if inputs[step, col + j] > 0.5 else 0.0
        if cmd != mv_s[j, L.MVS_TARGET]:
            mv_s[j, L.MVS_TARGET] = cmd
            delay = mv_r[j, L.MV_ON_DELAY] if cmd > 0.5 else mv_r[j, L.MV_OFF_DELAY]
            mv_s[j, L.MVS_START] = t + delay
        # a stuck spool sits where it sticks; the solenoid's target and dead time run on, so
        # that freed it travels on from there
        stuck = mv_r[j, L.MV_STUCK]
        if not math.isnan(stuck):
            mv_s[j, L.MVS_POSITION] = stuck
        mj = mv_s[j, L.MVS_POSITION]
        if mj != mpos[j]:
            same = False
        mpos[j] = mj
        if mj == mv_s[j, L.MVS_TARGET] or not math.isnan(stuck):
            continue
        moving = t + h - max(t, mv_s[j, L.MVS_START])
        if moving > 0.0:
            dm = moving / mv_r[j, L.MV_TRAVEL]
            if mv_s[j, L.MVS_TARGET] > mj:
                mv_s[j, L.MVS_POSITION] = min(mj + dm, 1.0)
            else:
                mv_s[j, L.MVS_POSITION] = max(mj - dm, 0.0)
    return same


@njit(inline="always", error_model="numpy")
def _routing(sel: int, route: np.ndarray, mpos: np.ndarray, W: np.ndarray) -> None:
    """Routing weights W[cylinder, node]: fixed by the selector, in D the multilinear blend
    of the routing tables over the MV positions."""
    W[:, :] = 0.0
    ncyl, nmv = W.shape[0], mpos.shape[0]
    if sel != L.SEL_D:
        for c in range(ncyl):
            if route[sel, c] >= 0:
                W[c, route[sel, c]] = 1.0
        return
    for bits in range(1 << nmv):
        wgt = 1.0
        for j in range(nmv):
            # bit j of the routing key is MV j (MV1 is the leftmost digit)
            on = (bits >> (nmv - 1 - j)) & 1
            wgt *= mpos[j] if on == 1 else 1.0 - mpos[j]
        if wgt <= 0.0:
            continue
        for c in range(ncyl):
            ch = route[L.ROUTE_BY_MVS + bits, c]
            if ch >= 0:
                W[c, ch] += wgt


# Called, not inlined: a step whose modes changed (rare), kept out of the loop's body.
@njit(error_model="numpy")
def _project(P_all: np.ndarray, G_all: np.ndarray, cfg: int, wn: np.ndarray, g: np.ndarray) -> None:
    """The speeds wn onto the constraints of configuration cfg (g: room for its rows)."""
    m, n = G_all.shape[1], G_all.shape[2]
    for r in range(m):
        s_ = 0.0
        for j in range(n):
            s_ += G_all[cfg, r, j] * wn[j]
        g[r] = s_
    for i in range(n):
        s_ = 0.0
        for r in range(m):
            s_ += P_all[cfg, i, r] * g[r]
        wn[i] -= s_


# Called, not inlined: it runs while a shift valve moves or the selector changes, and kept
# out of the loop's body it leaves the step's own code smaller.
@njit(error_model="numpy")
def _reroute(
    sel: int, route: np.ndarray, mpos: np.ndarray, W: np.ndarray, feeds: np.ndarray,
    feed_node: np.ndarray, cyl_s: np.ndarray,
) -> None:  # fmt: skip
    """New routing weights W, and each cylinder's routed channels (feeds, feed_node); a
    cylinder fed now is no longer idle (one still exhausted stays so)."""
    _routing(sel, route, mpos, W)
    for c in range(W.shape[0]):
        feeds[c] = 0
        for nd in range(W.shape[1]):
            if W[c, nd] > 0.0:
                feed_node[c, feeds[c]] = nd
                feeds[c] += 1
        if feeds[c] > 0:
            cyl_s[c, L.CYLS_IDLE] = 0.0


@njit(inline="always", error_model="numpy")
def _cylinders(
    h: float,
    w: np.ndarray,
    xcyl: np.ndarray,
    pcyl: np.ndarray,
    pnode: np.ndarray,
    W: np.ndarray,
    feeds: np.ndarray,  # [c]: how many channels W routes to cylinder c
    feed_node: np.ndarray,  # [c, j]: which
    cyl_s: np.ndarray,  # [c, L.CYLS_*]: its position two updates ago; whether it is idle
    cyl_i: np.ndarray,
    cyl_r: np.ndarray,
    pl2: float,
) -> float:
    """Point-implicit piston update x += h·f/(1 − h·f') of every cylinder, with its chamber
    pressure from the massless piston's force balance; the seal flow at the new pressures.
    A feed is its orifice in series with its laminar passage (passage_flow).

    An exhausted cylinder without centrifugal pressure that has come to rest against its
    back stop (its update leaves it where it was, or flips it between two positions one
    rounding apart) is idle: it is skipped until its routing, a fault or the oil's
    temperature changes it (the caller clears CYLS_IDLE). Nothing it reads changes
    meanwhile, so it would stay there (or within that rounding)."""
    q_seal = 0.0
    for c in range(cyl_i.shape[0]):
        if cyl_s[c, L.CYLS_IDLE] > 0.5:
            q_seal += cyl_r[c, L.CYL_LEAK] * max(pcyl[c], 0.0)
            continue
        area, f0, kspr = cyl_r[c, L.CYL_AREA], cyl_r[c, L.CYL_F0], cyl_r[c, L.CYL_K]
        stroke, kpack = cyl_r[c, L.CYL_STROKE], cyl_r[c, L.CYL_K_PACK]
        leak, kfeed, kex = cyl_r[c, L.CYL_LEAK], cyl_r[c, L.CYL_K_FEED], cyl_r[c, L.CYL_K_EXHAUST]
        rlam = cyl_r[c, L.CYL_R_LAM]
        pcf = 0.0
        if cyl_i[c, L.CYL_CF_SHAFT] >= 0:
            pcf = centrifugal_pressure(cyl_r[c, L.CYL_CF], w[cyl_i[c, L.CYL_CF_SHAFT]])[0]
        x = xcyl[c]
        load, dload = piston_load(x, f0, kspr, stroke, kpack)
        p = load / area - pcf
        dpdx = dload / area
        q = -leak * p
        dq = -leak
        if cyl_i[c, L.CYL_FEED] >= 0:
            qq, dd = passage_flow(kfeed, pl2, rlam, pnode[cyl_i[c, L.CYL_FEED]] - p)
            q += qq
            dq -= dd
        else:
            routed = 0.0
            for j in range(feeds[c]):  # the channels routed to it (W's nonzero entries)
                nd = feed_node[c, j]
                wgt = W[c, nd]
                qq, dd = passage_flow(kfeed, pl2, rlam, pnode[nd] - p)
                q += wgt * qq
                dq -= wgt * dd
                routed += wgt
            ex = 1.0 - routed
            if ex > 1e-12:
                qq, dd = orifice_flow(kex, pl2, p)
                q -= ex * qq
                dq -= ex * dd
        f = q / area
        fd = dq * dpdx / area
        xcyl[c] = x + h * f / (1.0 - h * fd)
        pcyl[c] = piston_load(xcyl[c], f0, kspr, stroke, kpack)[0] / area - pcf
        still = xcyl[c] == x or xcyl[c] == cyl_s[c, L.CYLS_PREV]
        if still and feeds[c] == 0 and cyl_i[c, L.CYL_FEED] < 0 and cyl_i[c, L.CYL_CF_SHAFT] < 0:
            cyl_s[c, L.CYLS_IDLE] = 1.0
        cyl_s[c, L.CYLS_PREV] = x
        q_seal += leak * max(pcyl[c], 0.0)
    return q_seal


def _run_steps(
    nsteps: int,
    h: float,
    step0: int,
    fstate: np.ndarray,  # the state (L.STATE_ARRAYS): floats, changed in place
    istate: np.ndarray,  # its integers (the modes)
    ops: np.ndarray,  # every configuration's A B P G (L.OPS_ARRAYS)
    fmodel: np.ndarray,  # the packed model (L.KERNEL_ARRAYS): floats
    imodel: np.ndarray,  # its integers
    table: np.ndarray,  # where each array sits in its buffer (gbtest.plant.flat), by L.*
    inputs: np.ndarray,  # per step: L.IN_* columns, the EDS currents, the MV commands
    pl2: float,
    out: np.ndarray,  # [nsteps // out_stride, nout]
    out_stride: int,
    out_phase: int,  # steps since the last output instant when the call starts
    status: np.ndarray,  # [L.STATUS_WIDTH]: steps whose mode iteration ran out, divergence
    frozen: bool = False,  # hydraulics only: speeds, angles and modes held, nothing recorded
) -> None:
    """Step the plant nsteps times from step0 (step h, s), recording every out_stride-th."""
    views = _views(fstate, istate, ops, fmodel, imodel, table)
    _steps(  # type: ignore[call-arg]
        nsteps, h, step0, *views, inputs, pl2, out, out_stride, out_phase, status, frozen,
        np.zeros(0, dtype=np.int64),
    )  # fmt: skip


@njit(inline="always")
def _views(
    fstate: np.ndarray,
    istate: np.ndarray,
    ops: np.ndarray,
    fmodel: np.ndarray,
    imodel: np.ndarray,
    t: np.ndarray,
) -> tuple:  # type: ignore[type-arg]
    """The arrays ``_steps`` takes, in its order, out of the buffers (rows as L.*_ARRAYS;
    the fixed integer tables, L.FIXED_ARRAYS, are compiled in instead)."""
    s, o, m = 0, L.ROW_OPS, L.ROW_MODEL
    return (
        view1(fstate, t, s), view1(fstate, t, s + 1), view1(istate, t, s + 2),  # w phi modes
        view1(fstate, t, s + 3), view1(fstate, t, s + 4), view1(fstate, t, s + 5),  # xcyl..pnode
        view1(fstate, t, s + 6), view2(fstate, t, s + 7), view1(fstate, t, s + 8),  # pcyl..oil
        view2(fstate, t, s + 9),  # cyl_s
        view3(ops, t, o), view3(ops, t, o + 1), view3(ops, t, o + 2), view3(ops, t, o + 3),
        view2(imodel, t, m), view2(fmodel, t, m + 1), view2(fmodel, t, m + 2),  # fint freal fmu
        view1(fmodel, t, m + 4), view2(fmodel, t, m + 5),  # eng_r eng_tab
        view2(fmodel, t, m + 7), view1(fmodel, t, m + 9),  # conv_tab veh_r
        view2(fmodel, t, m + 11), view1(fmodel, t, m + 13),  # sd_r pump_r
        view2(fmodel, t, m + 15), view2(fmodel, t, m + 16),  # ops_r eds_r
        view2(fmodel, t, m + 18), view2(fmodel, t, m + 20),  # cyl_r mv_r
        view2(fmodel, t, m + 22), view2(fmodel, t, m + 23),  # con_r con_g
        view2(fmodel, t, m + 25),  # drag_r
        view1(fmodel, t, m + 26), view1(fmodel, t, m + 27),  # therm_r gear_r
    )  # fmt: skip


# What is compiled into the kernel besides this file: the views' code, and the layout's
# constants (its cache is stamped with them)
_run_steps.__gbtest_sources__ = (flat.__file__, L.__file__)  # type: ignore[attr-defined]


def kernel_for(structure: Structure) -> Any:
    """``_run_steps`` compiled for this structure (causal_specialise), called with its
    arguments: ``kernel_for(s)(nsteps, h, step0, fstate, ..., frozen)``."""
    return specialise(_run_steps, _steps, structure)


@njit(error_model="numpy")
def _steps(
    nsteps: int,
    h: float,
    step0: int,
    w: np.ndarray,
    phi: np.ndarray,
    modes: np.ndarray,
    xcyl: np.ndarray,
    pcmd: np.ndarray,
    pnode: np.ndarray,
    pcyl: np.ndarray,  # chamber pressures at the end of the last step (Pa)
    mv_s: np.ndarray,  # the shift valves' state
    oil: np.ndarray,  # L.OIL_*: the sump's temperature (°C), the one the parameters are for
    cyl_s: np.ndarray,  # [c, L.CYLS_*]: the cylinders' idle state (_cylinders)
    A_all: np.ndarray, B_all: np.ndarray, P_all: np.ndarray, G_all: np.ndarray,
    fint: np.ndarray, freal: np.ndarray, fmu: np.ndarray,
    eng_r: np.ndarray, eng_tab: np.ndarray, conv_tab: np.ndarray, veh_r: np.ndarray,
    sd_r: np.ndarray, pump_r: np.ndarray, ops_r: np.ndarray, eds_r: np.ndarray,
    cyl_r: np.ndarray, mv_r: np.ndarray, con_r: np.ndarray, con_g: np.ndarray,
    drag_r: np.ndarray, therm_r: np.ndarray,
    gear_r: np.ndarray,  # [stuck mask]: the code of gear/actual (gearbox.gear_codes)
    inputs: np.ndarray,
    pl2: float,
    out: np.ndarray,
    out_stride: int,
    out_phase: int,
    status: np.ndarray,
    frozen: bool,
    clock: np.ndarray,  # the profiled build's ticks per part (L.PART_*); unused here
) -> None:  # fmt: skip
    # the sizes and the fixed tables, constants (causal_specialise)
    n, nf, ncyl, nnode, nmv, ne, nc = SIZES
    eng_i, conv_i, veh_i, sd_i, pump_i, ops_i, cyl_i, route, con_i, drag_i = FIXED
    if (w.shape[0], modes.shape[0], xcyl.shape[0], pnode.shape[0], mv_r.shape[0],
            eds_r.shape[0], A_all.shape[1], B_all.shape[1]) != (n, nf, ncyl, nnode, nmv, ne, n,
            nc + nf):  # fmt: skip
        status[L.STATUS_FOREIGN] = 1  # another gearbox's arrays: nothing stepped
        return
    fmu = fmu.reshape(fmu.size)  # flat, see _mu
    F = np.zeros(n)
    a = np.zeros(n)
    fn = np.zeros(nf)
    wn = np.zeros(n)
    Ft = np.zeros(n)  # loads plus sliding friction torques
    kmu = np.ones(nf)  # each element's factor on its mu table this step (_mu_scale)
    tauf = np.zeros(nf)  # each element's slip torque in the last mode iteration
    thermal = therm_r[L.THERM_ON] > 0.5
    last_grade, cos_g, sin_g = math.nan, 1.0, 0.0
    W = np.zeros((ncyl, nnode))
    feeds = np.zeros(ncyl, dtype=np.int64)  # each cylinder's routed channels, W[c] > 0
    feed_node = np.zeros((ncyl, nnode), dtype=np.int64)
    mpos = np.zeros(nmv)
    g = np.zeros(nc + nf)
    mpos[:] = -1.0
    line = pump_i[L.PUMP_NODE]
    p_laminar = math.sqrt(pl2)  # Pa: floor of the line pressure in g_seal (an empty line)
    q_seal = 0.0  # m³/s through the cylinder seals at the last step's chamber pressures
    for c in range(ncyl):
        q_seal += cyl_r[c, L.CYL_LEAK] * max(pcyl[c], 0.0)
    last_sel = -1
    row = 0
    to_out = out_stride - out_phase % out_stride  # steps to the next output instant
    c_nodes, c_cyl, c_shafts, c_mvs, c_elements, c_constraints, _ = out_columns(
        nnode, ncyl, n, nmv, nf, nc
    )
    eds_last = np.full((ne, 2), math.nan)  # each EDS's last current and target (_eds_lags)
    mu0 = np.zeros(nf)  # each element's mu table at zero slip (fmu is fixed within a call)
    for k in range(nf):
        mu0[k] = _mu(fmu, k, 0.0)
    cfg = 0
    lossy = False
    for r in range(nc):
        lossy = lossy or con_r[r, L.CON_LOSS] > 0.0
    _tick(clock, L.PART_LAST)
    for step in range(nsteps):
        t = (step0 + step) * h  # from the step count: chunked runs stay bit-identical
        sel = int(inputs[step, L.IN_SELECTOR] + 0.5)
        if thermal and abs(oil[L.OIL_T] - oil[L.OIL_APPLIED]) > therm_r[L.VISC_BAND]:
            _follow_oil(oil, therm_r, cyl_r, pump_r, freal, fmu)
            cyl_s[:, L.CYLS_IDLE] = 0.0  # their leakage is the new temperature's
        _tick(clock, L.PART_OIL)

        # --- hydraulics: valves, shift valves and routing, cylinders ------------------------
        q_pump, a_l, k_d = _line_flows(
            pump_r, w[pump_i[L.PUMP_SHAFT]], q_seal, pnode[line], p_laminar
        )
        p_sus = _line_limit(pump_r, q_pump, a_l, k_d)
        _eds_lags(inputs, step, ne, eds_r, pcmd, eds_last)
        _valve_ops(eds_r, ops_i, ops_r, pcmd, pnode, line, (q_pump, a_l, k_d, p_sus))
        _tick(clock, L.PART_VALVES)
        same = _shift_valves(t, h, inputs, step, L.IN_EDS + ne, nmv, mv_r, mv_s, mpos)
        same = same and sel == last_sel
        if not same:  # the valves have moved: new routing weights
            _reroute(sel, route, mpos, W, feeds, feed_node, cyl_s)
        last_sel = sel
        _tick(clock, L.PART_ROUTING)
        q_seal = _cylinders(h, w, xcyl, pcyl, pnode, W, feeds, feed_node, cyl_s, cyl_i, cyl_r, pl2)
        _tick(clock, L.PART_CYLINDERS)
        if frozen:
            continue  # the drivetrain stands still in time: a start settles its valves

        # --- drivetrain: normal forces, loads, friction modes and the step ------------------
        brake, grade = inputs[step, L.IN_BRAKE], inputs[step, L.IN_GRADE]
        road = inputs[step, L.IN_ROAD]
        if grade != last_grade:  # the road's angle: its trigonometry once per grade
            theta = math.atan(grade)
            cos_g, sin_g, last_grade = math.cos(theta), math.sin(theta), grade
        for k in range(nf):
            src, idx = fint[k, L.FI_SOURCE], fint[k, L.FI_SOURCE_INDEX]
            if src == L.SRC_CYLINDER:
                fp = pack_force(xcyl[idx], cyl_r[idx, L.CYL_STROKE], cyl_r[idx, L.CYL_K_PACK])[0]
                fn[k] = max(fp, 0.0)  # the pack presses the plates; the back stop does not
            elif src == L.SRC_BRAKE:
                fn[k] = freal[k, L.FR_FN_MAX] * brake
            elif src == L.SRC_AXLE:
                fn[k] = freal[k, L.FR_FN_MAX] * (
                    freal[k, L.FR_SHARE] * cos_g + freal[k, L.FR_TRANSFER] * sin_g
                )
            else:
                fn[k] = freal[k, L.FR_FN_MAX] * cos_g
            kmu[k] = _mu_scale(fmu, freal, k, fn[k]) if fn[k] > 0.0 else freal[k, L.FR_MU_K]
        _tick(clock, L.PART_NORMAL)
        for i in range(n):
            F[i] = 0.0
        es = eng_i[L.ENG_SHAFT]
        v_cap = 1.0
        if eng_i[L.ENG_BODY] >= 0:  # the speed limiter and traction control
            v_cap = road_cap(
                w[eng_i[L.ENG_BODY]], w[eng_i[L.ENG_WHEELS]], eng_r[L.ENG_ROAD_RADIUS],
                eng_r[L.ENG_V_MAX], eng_r[L.ENG_V_BAND], eng_r[L.ENG_SLIP_MAX],
                eng_r[L.ENG_SLIP_BAND],
            )[0]  # fmt: skip
        F[es] += engine_torque(
            w[es], inputs[step, L.IN_PEDAL], inputs[step, L.IN_T_REQUEST],
            eng_tab[L.ENG_TAB_FULL], eng_tab[L.ENG_TAB_FULL + 1], eng_i[L.ENG_N_FULL],
            eng_tab[L.ENG_TAB_DRAG], eng_tab[L.ENG_TAB_DRAG + 1], eng_i[L.ENG_N_DRAG],
            eng_tab[L.ENG_TAB_PEDAL], eng_tab[L.ENG_TAB_PEDAL + 1], eng_i[L.ENG_N_PEDAL],
            eng_r[L.ENG_W_STALL], eng_r[L.ENG_W_IDLE], eng_r[L.ENG_K_IDLE],
            eng_r[L.ENG_W_CUT], eng_r[L.ENG_W_BAND], v_cap,
        )[0]  # fmt: skip
        imp, tur = conv_i[L.CONV_IMPELLER], conv_i[L.CONV_TURBINE]
        tp, tt = converter_torques(
            w[imp], w[tur],
            conv_tab[L.CONV_TAB_CAPACITY], conv_tab[L.CONV_TAB_CAPACITY + 1],
            conv_i[L.CONV_N_CAPACITY],
            conv_tab[L.CONV_TAB_RATIO], conv_tab[L.CONV_TAB_RATIO + 1], conv_i[L.CONV_N_RATIO],
        )  # fmt: skip
        F[imp] -= tp
        F[tur] += tt
        # what warms the oil besides the slip and the meshes: the converter's loss, the
        # flagged spin losses, and all the pump's drive power
        q_oil = (tp * w[imp] - tt * w[tur]) * conv_i[L.CONV_HEAT]
        vs = veh_i[L.VEH_SHAFT]
        F[vs] += road_load_at(
            w[vs], sin_g, veh_r[L.VEH_MASS], veh_r[L.VEH_RADIUS], veh_r[L.VEH_CW_AREA],
            veh_r[L.VEH_RHO_AIR],
        )  # fmt: skip
        for s in range(sd_i.shape[0]):
            ia, ib = sd_i[s, L.SD_A], sd_i[s, L.SD_B]
            pa = phi[ia] if ia >= 0 else 0.0
            wa = w[ia] if ia >= 0 else 0.0
            tau = spring_damper_torque(
                phi[ib] - pa, w[ib] - wa, sd_r[s, L.SD_C], sd_r[s, L.SD_D], sd_r[s, L.SD_PHI_REL0]
            )
            if ia >= 0:
                F[ia] += tau
            F[ib] -= tau
        for d in range(drag_i.shape[0]):
            ds = drag_i[d, L.DRAG_SHAFT]
            td = drag_torque(w[ds], drag_r[d, L.DRAG_D1], drag_r[d, L.DRAG_D2])[0]
            F[ds] += td
            q_oil -= td * w[ds] * drag_i[d, L.DRAG_HEAT]
        tpump = pump_torque(pump_r[L.PUMP_TORQUE], pnode[line])
        F[pump_i[L.PUMP_SHAFT]] -= tpump
        q_oil += tpump * w[pump_i[L.PUMP_SHAFT]]
        _tick(clock, L.PART_LOADS)
        changed = False
        for k in range(nf):
            if fint[k, L.FI_ONE_WAY] == 0:  # clutch / brake
                if fn[k] <= 0.0:
                    if modes[k] != FREE:
                        modes[k] = FREE
                        changed = True
                elif modes[k] == FREE:
                    ia, ib = fint[k, L.FI_A], fint[k, L.FI_B]
                    modes[k] = engaging_mode(w[ib] - (w[ia] if ia >= 0 else 0.0))
                    changed = True
        _tick(clock, L.PART_ENGAGE)
        broke = 0
        settled = False
        q_iter = 0.0  # the slip and mesh heat of the last mode iteration, W
        for _it in range(2 * nf + 2):
            q_iter = 0.0
            cfg = 0
            for k in range(nf):
                if modes[k] == STUCK:
                    cfg |= 1 << k
            for i in range(n):
                Ft[i] = F[i]
            for k in range(nf):
                md = modes[k]
                if md != STUCK:
                    ia, ib = fint[k, L.FI_A], fint[k, L.FI_B]
                    wr = w[ib] - (w[ia] if ia >= 0 else 0.0)
                    # the oil film's drag while it slips
                    tau = film_drag(wr, freal[k, L.FR_DRAG], freal[k, L.FR_DRAG_MAX])[0]
                    if md == FORWARD:
                        mu = _mu_of(fmu, fint, freal, kmu, k, wr, 1.0, road)
                        tau += sliding_torque(freal[k, L.FR_CGEO], fn[k], mu)
                    elif md == BACKWARD:
                        mu = _mu_of(fmu, fint, freal, kmu, k, -wr, -1.0, road)
                        tau -= sliding_torque(freal[k, L.FR_CGEO], fn[k], mu)
                    tauf[k] = tau
                    q_iter += tau * wr * fint[k, L.FI_HEAT]
                    if ia >= 0:
                        Ft[ia] += tau
                    Ft[ib] -= tau
            _tick(clock, L.PART_SLIP)
            if lossy:  # the meshes' losses at the lossless multipliers (mechanics.mesh)
                for r in range(nc):
                    s_ = 0.0
                    for j in range(n):
                        s_ += B_all[cfg, r, j] * Ft[j]
                    g[r] = s_
                for r in range(nc):
                    q_iter += con_i[r, L.CON_HEAT] * mesh_loss(
                        con_g[r], n, g[r], con_i[r, L.CON_CARRIER], con_r[r, L.CON_LOSS], w, Ft
                    )
            _tick(clock, L.PART_MESH)
            for i in range(n):
                s_ = 0.0
                for j in range(n):
                    s_ += A_all[cfg, i, j] * Ft[j]
                a[i] = s_
            _tick(clock, L.PART_SOLVE)
            # sliding elements whose slip would cross zero this step stick
            locked = False
            for k in range(nf):
                md = modes[k]
                if (md in (FORWARD, BACKWARD)) and not (broke >> k) & 1:
                    ia, ib = fint[k, L.FI_A], fint[k, L.FI_B]
                    wr = w[ib] - (w[ia] if ia >= 0 else 0.0)
                    ar = a[ib] - (a[ia] if ia >= 0 else 0.0)
                    wnext = wr + h * ar
                    if (md == FORWARD and wnext <= 0.0) or (md == BACKWARD and wnext >= 0.0):
                        modes[k] = STUCK
                        locked = True
            if locked:
                changed = True
                _tick(clock, L.PART_STICK)
                continue
            # the most overloaded stuck element breaks away
            best, kbest, dbest = 1.0, -1, 0
            for k in range(nf):
                if modes[k] != STUCK or (broke >> k) & 1:
                    continue
                r = nc + k
                s_ = 0.0
                for j in range(n):
                    s_ += B_all[cfg, r, j] * Ft[j]
                tauf[k] = s_  # what it holds, if it stays stuck
                if fint[k, L.FI_TYRE] == 1:  # its grip limit with the load it transfers
                    mu_s = effective_mu(
                        freal[k, L.FR_PEAK] * mu0[k] * kmu[k], road,
                        freal[k, L.FR_TRANSFER], 1.0 if s_ > 0.0 else -1.0,
                    )  # fmt: skip
                    cap = holding_capacity(1.0, mu_s, freal[k, L.FR_CGEO], fn[k])
                else:
                    cap = holding_capacity(
                        freal[k, L.FR_PEAK], mu0[k] * kmu[k], freal[k, L.FR_CGEO], fn[k]
                    )
                # within its capacity its ratio is at most 1 (the quotient rounds no higher),
                # never the most overloaded: the division is left out
                if fint[k, L.FI_ONE_WAY] == 1:
                    low = freal[k, L.FR_LOW]
                    cap = max(cap, low) if fn[k] > 0.0 else low
                    if cap > 0.0 and s_ <= cap:
                        continue
                    ratio = s_ / cap if cap > 0.0 else (1e30 if s_ > 0.0 else 0.0)
                    d = FORWARD
                else:
                    if cap > 0.0 and abs(s_) <= cap:
                        continue
                    ratio = abs(s_) / cap if cap > 0.0 else 1e30
                    d = FORWARD if s_ > 0.0 else BACKWARD
                if ratio > best:
                    best, kbest, dbest = ratio, k, d
            if kbest >= 0:
                modes[kbest] = dbest
                broke |= 1 << kbest
                changed = True
                _tick(clock, L.PART_STICK)
                continue
            settled = True
            _tick(clock, L.PART_STICK)
            break
        if not settled:
            status[L.STATUS_UNSETTLED] += 1
        for i in range(n):
            wn[i] = w[i] + h * a[i]
        if changed:
            _project(P_all, G_all, cfg, wn, g)
        if thermal:
            oil[L.OIL_T] += h * thermal_rate(
                q_oil + q_iter, oil[L.OIL_T], therm_r[L.THERM_C], therm_r[L.THERM_G],
                therm_r[L.THERM_COOLANT],
            )  # fmt: skip
        for i in range(n):
            w[i] = wn[i]
            phi[i] += h * w[i]
        _tick(clock, L.PART_STEP)

        # --- record -------------------------------------------------------------------------
        to_out -= 1
        if to_out == 0 and row < out.shape[0]:
            to_out = out_stride
            out[row, L.OUT_T] = (step0 + step + 1) * h
            for i in range(nnode):
                out[row, c_nodes + i] = pnode[i]
            for c in range(ncyl):
                col = c_cyl + L.OUT_CYL_WIDTH * c
                out[row, col + L.OUT_CYL_P] = pcyl[c]
                out[row, col + L.OUT_CYL_X] = xcyl[c]
            for i in range(n):
                col = c_shafts + L.OUT_SHAFT_WIDTH * i
                out[row, col + L.OUT_SHAFT_W] = w[i]
                out[row, col + L.OUT_SHAFT_A] = a[i]
            for j in range(nmv):
                out[row, c_mvs + j] = mv_s[j, L.MVS_POSITION]
            stuck = 0
            for k in range(nf):
                md = modes[k]
                if md == STUCK:
                    stuck |= 1 << k
                if md == STUCK and (broke >> k) & 1:  # stuck again after breaking away
                    s_ = 0.0
                    for j in range(n):
                        s_ += B_all[cfg, nc + k, j] * Ft[j]
                    tau = s_
                else:  # as the settled mode iteration found it (held, or sliding)
                    tau = tauf[k]
                col = c_elements + L.OUT_ELEMENT_WIDTH * k
                out[row, col + L.OUT_ELEMENT_MODE] = md
                out[row, col + L.OUT_ELEMENT_TAU] = tau
            for r in range(nc):
                s_ = 0.0
                for j in range(n):
                    s_ += B_all[cfg, r, j] * Ft[j]
                out[row, c_constraints + r] = s_
            out[row, c_constraints + nc + L.OUT_OIL] = oil[L.OIL_T]
            out[row, c_constraints + nc + L.OUT_GEAR] = gear_r[stuck]
            row += 1
        _tick(clock, L.PART_RECORD)
    # A value far outside what the parameters were made for (checked ranges keep the
    # reference data away from it); NaN would reach the CAN codec and the KPIs. Here, not by
    # the caller: numpy's sums cost more than a closed-loop advance's steps.
    total = 0.0
    for i in range(n):
        total += w[i]
    for i in range(nnode):
        total += pnode[i]
    if not math.isfinite(total):
        status[L.STATUS_DIVERGED] = 1
