"""The acausal reference's right-hand side, Jacobian and event terms, compiled with numba.

The same equations as the Python evaluation (``mechanics/simulate.py`` with
``hydraulics/acausal.py``), connected the same way and in the same order: each component's
law is its ``@equation``, called here compiled; what is written here is how the acausal
formulation connects them (the network's forces and mode solve, the lumped oil volumes at
the nodes). The Python evaluation stays the reference: ``tests/unit/plant/test_acausal_jit.py``
holds the two equal, state by state and run by run.

Entry points (cached on disk, ``plant/jit.py``): ``rhs``, ``jacobian``, ``evaluate`` (the
accelerations, constraint torques, element torques and holding capacities at one state) and
``evaluate_rows`` (the same at many output instants). Each reads the packed tables
(``acausal_layout``), the inputs at the instant (``acausal_pack.Inputs``), the mode
configuration's operators A and B (``Network.system``) and its modes and free flags ``st``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from gbtest.hydraulics.acausal import DT_JAC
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
    regulator_setpoint,
    spool_edge,
    thermal_rate,
)
from gbtest.hydraulics.oil import bulk_modulus, orifice_flow, passage_flow
from gbtest.hydraulics.viscosity import walther_viscosity
from gbtest.mechanics.converter import converter_slopes, converter_torques
from gbtest.mechanics.engine import engine_torque, road_cap
from gbtest.mechanics.friction import (
    BACKWARD,
    FORWARD,
    FREE,
    STUCK,
    effective_mu,
    effective_mu_slope,
    film_drag,
    held_linear,
    holding_capacity,
    mu_linear,
    mu_slope,
    sliding_torque,
    viscous_drag,
)
from gbtest.mechanics.loads import drag_torque, quadratic_torque, spring_damper_torque
from gbtest.mechanics.mesh import mesh_loss
from gbtest.mechanics.vehicle import road_load_slope, road_load_torque
from gbtest.plant import acausal_layout as AL
from gbtest.plant import causal_layout as CL
from gbtest.plant.acausal_layout import section
from gbtest.plant.jit import kernel, register_equations

register_equations()  # the helpers below are compiled before any kernel is

# -- what the oil's temperature sets ------------------------------------------------------------


# Called, not inlined (as the causal kernel's _follow_oil, and for its reason: the temperature
# table's interpolation inlined with an early return of its own compiled one segment off).
@njit(error_model="numpy")
def _oil(
    temp: float,
    R: np.ndarray,
    Z: np.ndarray,
    MU: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The parameters set_oil_temperature sets for this temperature: each cylinder's seal
    leakage and feed passage's resistance, each pump's gap leakage, each element's film drag,
    its level and mu's temperature factor."""
    ratio, nu = 1.0, 0.0
    visc = Z[AL.H_MISC, AL.M_VISC] == 1
    if visc:
        nu = walther_viscosity(R[AL.H_MISC, AL.O_WALTHER_A], R[AL.H_MISC, AL.O_WALTHER_B], temp)
        ratio = nu / R[AL.H_MISC, AL.O_NU_REF]
    r0, ncyl = section(Z, AL.S_CYL)
    cyl_p = np.empty((ncyl, 2))
    for c in range(ncyl):
        row = r0 + c
        if visc:
            rat, r_lam = ratio, R[row, AL.CYL_R_PER_NU] * (nu * 1e-6)
        else:
            rat, r_lam = R[row, AL.CYL_RATIO_FIXED], R[row, AL.CYL_R_FIXED]
        cyl_p[c, 0] = laminar_leakage(R[row, AL.CYL_LEAK_REF], rat, R[row, AL.CYL_LEAK_EXTRA])
        cyl_p[c, 1] = r_lam
    r0, npump = section(Z, AL.S_PUMP)
    pump_leak = np.empty(npump)
    for j in range(npump):
        rat = ratio if visc else R[r0 + j, AL.PUMP_RATIO]
        pump_leak[j] = laminar_leakage(R[r0 + j, AL.PUMP_LEAK_REF], rat, 0.0)
    r0, nf = section(Z, AL.S_FRICTION)
    fr_p = np.empty((nf, 3))
    flat = MU.reshape(MU.size)
    for k in range(nf):
        row = r0 + k
        d = R[row, AL.FR_DRAG_REF]
        if d != 0.0:
            fr_p[k, 0], fr_p[k, 1] = viscous_drag(d, R[row, AL.FR_DRAG_MAX_REF], ratio)
        else:
            fr_p[k, 0], fr_p[k, 1] = 0.0, R[row, AL.FR_DRAG_MAX_FIXED]
        base = k * CL.MU_WIDTH
        npt = int(flat[base + CL.MUT_N])
        if npt == 1:
            fr_p[k, 2] = flat[base + CL.MUT_K]
        else:
            fr_p[k, 2] = held_linear(flat, flat, base + CL.MUT_X, base + CL.MUT_K, npt, temp)
    return cyl_p, pump_leak, fr_p


# -- friction ---------------------------------------------------------------------------------


@njit(inline="always", error_model="numpy")
def _mu_scale(
    R: np.ndarray, flat: np.ndarray, fr_p: np.ndarray, k: int, row: int, fn: float
) -> float:
    """mu_factor · the temperature's factor · mu_pressure at this normal force
    (FrictionElement.mu without its table)."""
    base = k * CL.MU_WIDTH
    npp = int(flat[base + CL.MUP_N])
    if npp == 1:
        lf = flat[base + CL.MUP_K]
    else:
        lf = held_linear(
            flat, flat, base + CL.MUP_X, base + CL.MUP_K, npp, fn / R[row, AL.FR_FN_MAX]
        )
    return float(R[row, AL.FR_MU_FACTOR] * fr_p[k, 2] * lf)


@njit(inline="always", error_model="numpy")
def _mu_pos(flat: np.ndarray, k: int, w_rel: float) -> float:
    base = k * CL.MU_WIDTH
    return mu_linear(flat, flat, base + CL.MU_W, base + CL.MU_MU, int(flat[base + CL.MU_N]), w_rel)


@njit(error_model="numpy")
def _sliding(
    R: np.ndarray, Z: np.ndarray, flat: np.ndarray, fr_p: np.ndarray,
    k: int, row: int, w_rel: float, md: int, fn: float, u: np.ndarray,
) -> float:  # fmt: skip
    """FrictionElement.sliding_torque."""
    if md == FREE or fn <= 0.0:
        return 0.0
    if md != FORWARD and md != BACKWARD:
        return 0.0
    x = w_rel if md == FORWARD else -w_rel
    mu = _mu_scale(R, flat, fr_p, k, row, fn) * _mu_pos(flat, k, x)
    col = Z[row, AL.FR_U_ROAD]
    if col >= 0:
        mu = effective_mu(mu, u[col], R[row, AL.FR_TRANSFER], float(md))
    tau = sliding_torque(R[row, AL.FR_CGEO], fn, mu)
    return tau if md == FORWARD else -tau


@njit(error_model="numpy")
def _slip_torque(
    R: np.ndarray, Z: np.ndarray, flat: np.ndarray, fr_p: np.ndarray,
    k: int, row: int, w_rel: float, md: int, free: bool, fn: float, u: np.ndarray,
) -> float:  # fmt: skip
    """FrictionElement.slip_torque: the film's drag, and the sliding torque unless free."""
    tau = film_drag(w_rel, fr_p[k, 0], fr_p[k, 1])[0]
    if md != FREE and not (free and Z[row, AL.FR_ONE_WAY] == 0):
        tau += _sliding(R, Z, flat, fr_p, k, row, w_rel, md, fn, u)
    return tau


@njit(error_model="numpy")
def _sliding_slope(
    R: np.ndarray, Z: np.ndarray, flat: np.ndarray, fr_p: np.ndarray,
    k: int, row: int, w_rel: float, md: int, fn: float, u: np.ndarray,
) -> float:  # fmt: skip
    """FrictionElement.sliding_slope."""
    if md == FREE or fn <= 0.0:
        return 0.0
    x = w_rel if md == FORWARD else -w_rel
    base = k * CL.MU_WIDTH
    kf = _mu_scale(R, flat, fr_p, k, row, fn)
    ms = mu_slope(flat, flat, base + CL.MU_W, base + CL.MU_MU, int(flat[base + CL.MU_N]), x)
    slope = R[row, AL.FR_CGEO] * fn * kf * ms
    col = Z[row, AL.FR_U_ROAD]
    if col < 0:
        return float(slope)
    mu0 = _mu_scale(R, flat, fr_p, k, row, 0.0) * _mu_pos(flat, k, x)  # mu(x): no normal force
    return float(slope * effective_mu_slope(mu0, u[col], R[row, AL.FR_TRANSFER], float(md)))


@njit(error_model="numpy")
def _capacity(
    R: np.ndarray, Z: np.ndarray, flat: np.ndarray, fr_p: np.ndarray,
    k: int, row: int, free: bool, fn: float, u: np.ndarray,
) -> float:  # fmt: skip
    """FrictionElement.tau0_max for a torque of the forward sign."""
    peak, cgeo = R[row, AL.FR_PEAK], R[row, AL.FR_CGEO]
    if Z[row, AL.FR_ONE_WAY] == 1:
        low = R[row, AL.FR_LOW]
        if free:
            return float(low)
        mu = _mu_scale(R, flat, fr_p, k, row, fn) * _mu_pos(flat, k, 0.0)
        return float(max(holding_capacity(peak, mu, cgeo, fn), low))
    col = Z[row, AL.FR_U_ROAD]
    if col < 0:
        mu = _mu_scale(R, flat, fr_p, k, row, fn) * _mu_pos(flat, k, 0.0)
        return holding_capacity(peak, mu, cgeo, fn)
    mu0 = _mu_scale(R, flat, fr_p, k, row, 0.0) * _mu_pos(flat, k, 0.0)
    mu_s = effective_mu(peak * mu0, u[col], R[row, AL.FR_TRANSFER], float(FORWARD))
    return holding_capacity(1.0, mu_s, cgeo, fn)


@njit(error_model="numpy")
def _normal_forces(h: np.ndarray, u: np.ndarray, R: np.ndarray, Z: np.ndarray) -> np.ndarray:
    """Each element's normal force (N): its cylinder's pack force (as the NormalForce signal
    carries it, a fraction of fn_max), else fn_max times its signal."""
    r0, nf = section(Z, AL.S_FRICTION)
    c0 = section(Z, AL.S_CYL)[0]
    ix0 = Z[AL.H_MISC, AL.M_IX0]
    fn = np.empty(nf)
    for k in range(nf):
        row = r0 + k
        c = Z[row, AL.FR_CYL]
        fn_max = R[row, AL.FR_FN_MAX]
        if c >= 0:
            cr = c0 + c
            fp = pack_force(h[ix0 + c], R[cr, AL.CYL_STROKE], R[cr, AL.CYL_K_PACK])[0]
            fn[k] = fn_max * (max(fp, 0.0) / fn_max)
        else:
            fn[k] = fn_max * u[Z[row, AL.FR_U_FN]]
    return fn


# -- the network's torques ----------------------------------------------------------------------


# The loads' laws are called, not inlined, where two entry points need them: inlined into each,
# numba compiled them twice over (its inlining is at the level of its own IR, and slow).
@njit(error_model="numpy")
def _engine(
    row: int,
    w: np.ndarray,
    u: np.ndarray,
    R: np.ndarray,
    Z: np.ndarray,
    TAB: np.ndarray,
) -> tuple[float, float, float, float]:
    """Engine.torque_and_slopes: its torque and the derivatives by its shaft's speed, the
    road body's and the driven wheels'."""
    cap, d_body, d_wheels = 1.0, 0.0, 0.0
    body = Z[row, AL.LD_S1]
    if body >= 0:
        cap, d_body, d_wheels = road_cap(
            w[body], w[Z[row, AL.LD_S2]], R[row, AL.ENG_RADIUS], R[row, AL.ENG_V_MAX],
            R[row, AL.ENG_V_BAND], R[row, AL.ENG_SLIP_MAX], R[row, AL.ENG_SLIP_BAND],
        )  # fmt: skip
    t0 = Z[row, AL.LD_TAB]
    tau, d_w, d_c = engine_torque(
        w[Z[row, AL.LD_S0]], u[Z[row, AL.LD_U0]], u[Z[row, AL.LD_U1]],
        TAB[t0], TAB[t0 + 1], Z[row, AL.LD_N0],
        TAB[t0 + 2], TAB[t0 + 3], Z[row, AL.LD_N1],
        TAB[t0 + 4], TAB[t0 + 5], Z[row, AL.LD_N2],
        R[row, AL.ENG_W_STALL], R[row, AL.ENG_W_IDLE], R[row, AL.ENG_K_IDLE],
        R[row, AL.ENG_W_CUT], R[row, AL.ENG_W_BAND], cap,
    )  # fmt: skip
    return tau, d_w, d_c * d_body, d_c * d_wheels


@njit(error_model="numpy")
def _forces(
    w: np.ndarray, phi: np.ndarray, u: np.ndarray, st: np.ndarray, fn: np.ndarray,
    fr_p: np.ndarray, R: np.ndarray, Z: np.ndarray, flat: np.ndarray,
    TAB: np.ndarray, F: np.ndarray, p_l: np.ndarray, p_f: np.ndarray,
) -> None:  # fmt: skip
    """Network.forces: the loads' and the slipping elements' torques into F (zeroed here),
    the power of each load and element."""
    F[:] = 0.0
    r0, nl = section(Z, AL.S_LOAD)
    for j in range(nl):
        row = r0 + j
        kind, s = Z[row, AL.LD_KIND], Z[row, AL.LD_S0]
        p = 0.0
        if kind == AL.LOAD_ENGINE:
            tau = _engine(row, w, u, R, Z, TAB)[0]
            F[s] += tau
            p = tau * w[s]
        elif kind == AL.LOAD_CONVERTER:
            b = Z[row, AL.LD_S1]
            t0 = Z[row, AL.LD_TAB]
            wp, wt = w[s], w[b]
            tp, tt = converter_torques(
                wp, wt, TAB[t0], TAB[t0 + 1], Z[row, AL.LD_N0],
                TAB[t0 + 2], TAB[t0 + 3], Z[row, AL.LD_N1],
            )  # fmt: skip
            F[s] -= tp
            F[b] += tt
            p = -tp * wp + tt * wt
        elif kind == AL.LOAD_ROAD:
            ws = w[s]
            tau = road_load_torque(
                ws, u[Z[row, AL.LD_U0]], R[row, AL.ROAD_MASS], R[row, AL.ROAD_RADIUS],
                R[row, AL.ROAD_CW_AREA], R[row, AL.ROAD_RHO],
            )  # fmt: skip
            F[s] += tau
            p = tau * ws
        elif kind == AL.LOAD_SPRING:
            a, b = s, Z[row, AL.LD_S1]
            w_rel = w[b] - (w[a] if a >= 0 else 0.0)
            phi_rel = phi[b] - (phi[a] if a >= 0 else 0.0)
            tau = spring_damper_torque(
                phi_rel, w_rel, R[row, AL.SPRING_C], R[row, AL.SPRING_D], R[row, AL.SPRING_PHI0]
            )
            if a >= 0:
                F[a] += tau
            F[b] -= tau
            p = -tau * w_rel
        elif kind == AL.LOAD_DRAG:
            ws = w[s]
            tau = drag_torque(ws, R[row, AL.DRAG_D1], R[row, AL.DRAG_D2])[0]
            F[s] += tau
            p = tau * ws
        elif kind == AL.LOAD_TORQUE:
            tau = u[Z[row, AL.LD_U0]]
            F[s] += tau
            p = tau * w[s]
        else:  # LOAD_QUADRATIC
            ws = w[s]
            tau = quadratic_torque(
                ws, R[row, AL.QUAD_TAU], R[row, AL.QUAD_W], Z[row, AL.LD_FLAG] == 1
            )[0]
            F[s] += tau
            p = tau * ws
        p_l[j] = p
    r0, nf = section(Z, AL.S_FRICTION)
    for k in range(nf):
        row = r0 + k
        md = st[k]
        free = st[nf + k] == 1
        idle = md == FREE or (free and Z[row, AL.FR_ONE_WAY] == 0)
        if md == STUCK or (idle and fr_p[k, 0] == 0.0):
            p_f[k] = 0.0
            continue
        a, b = Z[row, AL.FR_A], Z[row, AL.FR_B]
        w_rel = w[b] - (w[a] if a >= 0 else 0.0)
        tau = _slip_torque(R, Z, flat, fr_p, k, row, w_rel, md, free, fn[k], u)
        if a >= 0:
            F[a] += tau
        F[b] -= tau
        p_f[k] = -tau * w_rel


@njit(error_model="numpy")
def _pump_torques(h: np.ndarray, R: np.ndarray, Z: np.ndarray, F: np.ndarray) -> None:
    """AcausalHydraulics.add_torques: each pump's drive torque at its outlet pressure."""
    r0, npump = section(Z, AL.S_PUMP)
    for j in range(npump):
        row = r0 + j
        F[Z[row, AL.PUMP_SHAFT]] -= pump_torque(R[row, AL.PUMP_TORQUE], h[Z[row, AL.PUMP_OUT]])


@njit(error_model="numpy")
def _mesh_losses(
    w: np.ndarray,
    B: np.ndarray,
    F: np.ndarray,
    R: np.ndarray,
    Z: np.ndarray,
) -> tuple[float, float]:
    """Network.add_mesh_losses at the lossless solve's multipliers B[:nc]·F."""
    r0, nc = section(Z, AL.S_CON)
    n = w.shape[0]
    lam = np.empty(nc)
    for j in range(nc):
        s = 0.0
        for i in range(n):
            s += B[j, i] * F[i]
        lam[j] = s
    p = p_oil = 0.0
    for j in range(nc):
        row = r0 + j
        pj = mesh_loss(
            R[row, AL.CON_ROW : AL.CON_ROW + n], n, lam[j], Z[row, AL.CON_CARRIER],
            R[row, AL.CON_LOSS], w, F,
        )  # fmt: skip
        p += pj
        if Z[row, AL.CON_HEAT] == 1:
            p_oil += pj
    return p, p_oil


@njit(error_model="numpy")
def _heat(p_l: np.ndarray, p_f: np.ndarray, Z: np.ndarray) -> float:
    """Network.heat_into_oil: what the flagged loads and elements dissipate, W."""
    q = 0.0
    r0, nl = section(Z, AL.S_LOAD)
    for j in range(nl):
        if Z[r0 + j, AL.LD_HEAT] == 1:
            q -= p_l[j]
    r0, nf = section(Z, AL.S_FRICTION)
    for k in range(nf):
        if Z[r0 + k, AL.FR_HEAT] == 1:
            q -= p_f[k]
    return q


@njit(error_model="numpy")
def _drivetrain(
    y: np.ndarray, u: np.ndarray, B: np.ndarray, st: np.ndarray, fn: np.ndarray,
    fr_p: np.ndarray, R: np.ndarray, Z: np.ndarray, flat: np.ndarray,
    TAB: np.ndarray, F: np.ndarray, p_l: np.ndarray, p_f: np.ndarray,
) -> tuple[float, float]:  # fmt: skip
    """Simulator._evaluate up to the mode solve: the generalised torques F (loads, slip,
    pumps, mesh losses); the meshes' dissipated power and what warms the oil."""
    n = Z[AL.H_MISC, AL.M_N]
    w, phi, h = y[:n], y[n : 2 * n], y[2 * n :]
    _forces(w, phi, u, st, fn, fr_p, R, Z, flat, TAB, F, p_l, p_f)
    _pump_torques(h, R, Z, F)
    p_mesh = p_oil = 0.0
    if Z[AL.H_MISC, AL.M_LOSSY] == 1:
        p_mesh, p_oil = _mesh_losses(w, B, F, R, Z)
    nl, nf = section(Z, AL.S_LOAD)[1], section(Z, AL.S_FRICTION)[1]
    if nl + nf > 0:
        p_oil += _heat(p_l, p_f, Z)
    return p_mesh, p_oil


# -- the hydraulics -----------------------------------------------------------------------------


# called, not inlined: inlined at its ten places, it made the hydraulics' compile the longest
@njit(error_model="numpy")
def _flow(
    a: int, b: int, q: float, dqa: float, dqb: float, Q: np.ndarray, tank: np.ndarray,
    dQ: np.ndarray, dtank: np.ndarray, jac: bool,
) -> None:  # fmt: skip
    """q from node a to node b (-1: the sump); dqa, dqb: dq/dp_a, dq/dp_b (AcausalHydraulics
    ._eval's flow)."""
    if a >= 0:
        Q[a] -= q
    else:
        tank[0] -= q  # drawn from the sump
        if jac and b >= 0:
            dtank[b] -= dqb
    if b >= 0:
        Q[b] += q
    else:
        tank[0] += q
        if jac and a >= 0:
            dtank[a] += dqa
    if jac:
        if a >= 0:
            dQ[a, a] += -1.0 * dqa
            if b >= 0:
                dQ[a, b] += -1.0 * dqb
        if b >= 0:
            if a >= 0:
                dQ[b, a] += 1.0 * dqa
            dQ[b, b] += 1.0 * dqb


@njit(error_model="numpy")
def _drain(
    a: int, q: float, dqa: float, Q: np.ndarray, tank: np.ndarray, dQ: np.ndarray,
    dtank: np.ndarray, jac: bool,
) -> None:  # fmt: skip
    """q from node a to the sump (_flow to node -1, spelled apart: numba compiles a called
    function once for every literal argument it is given, and -1 is one)."""
    Q[a] -= q
    tank[0] += q
    if jac:
        dtank[a] += dqa
        dQ[a, a] += -1.0 * dqa


@njit(inline="always", error_model="numpy")
def _orifice(R: np.ndarray, area: float, dp: float) -> tuple[float, float]:
    """Oil.orifice."""
    k = R[AL.H_MISC, AL.O_CD] * area * R[AL.H_MISC, AL.O_SQ]
    return orifice_flow(k, R[AL.H_MISC, AL.O_PL2], dp)


@njit(error_model="numpy")
def _three_way(
    sup: int, o: int, pset: float, col: int, dset: float, band: float, area_max: float,
    p: np.ndarray, R: np.ndarray, Q: np.ndarray, tank: np.ndarray, dQ: np.ndarray,
    dtank: np.ndarray, jac: bool,
) -> None:  # fmt: skip
    """AcausalHydraulics._three_way: supply and exhaust edges of a spool that holds node o
    at pset, which depends with slope dset on state col (-1: on none)."""
    u = (pset - p[o]) / band
    s_sup, ds_sup = spool_edge(u, EDGE_SMOOTHING)
    s_ex, ds_ex = spool_edge(-u, EDGE_SMOOTHING)
    a_sup, a_ex = area_max * s_sup, area_max * s_ex
    q_s, dq_s = _orifice(R, a_sup, p[sup] - p[o])
    q_e, dq_e = _orifice(R, a_ex, p[o])
    _flow(sup, o, q_s, dq_s, -dq_s, Q, tank, dQ, dtank, jac)
    _drain(o, q_e, dq_e, Q, tank, dQ, dtank, jac)
    if not jac:
        return
    dqs_du = q_s / a_sup * area_max * ds_sup
    dqe_du = -q_e / a_ex * area_max * ds_ex
    d_out_du = dqs_du - dqe_du
    dQ[o, o] -= d_out_du / band
    dQ[sup, o] += dqs_du / band
    dtank[o] -= dqe_du / band
    if col >= 0:
        dQ[o, col] += d_out_du * dset / band
        dQ[sup, col] -= dqs_du * dset / band
        dtank[col] += dqe_du * dset / band


@njit(error_model="numpy")
def _routing(u: np.ndarray, R: np.ndarray, Z: np.ndarray, ncyl: int, nn: int) -> np.ndarray:
    """Actuation.routing as weights W[cylinder, node]: fixed by the selector, in D the
    multilinear blend of the routing tables over the MV positions."""
    W = np.zeros((ncyl, nn))
    r0 = section(Z, AL.S_ROUTE)[0]
    sel = int(u[AL.U_SELECTOR])
    if sel != CL.SEL_D:
        for c in range(ncyl):
            ch = Z[r0 + sel, c]
            if ch >= 0:
                W[c, ch] = 1.0
        return W
    nmv = Z[AL.H_MISC, AL.M_NMV]
    m0 = Z[AL.H_MISC, AL.M_U_MV]
    for bits in range(1 << nmv):
        wgt = 1.0
        for j in range(nmv):
            on = (bits >> (nmv - 1 - j)) & 1  # MV1 is the leftmost digit of the key
            wgt *= u[m0 + j] if on == 1 else 1.0 - u[m0 + j]
        if wgt <= 0.0:
            continue
        for c in range(ncyl):
            ch = Z[r0 + CL.ROUTE_BY_MVS + bits, c]
            if ch >= 0:
                W[c, ch] += wgt
    return W


@njit(error_model="numpy")
def _hydraulics(
    t: float, w: np.ndarray, h: np.ndarray, u: np.ndarray, cyl_p: np.ndarray,
    pump_leak: np.ndarray, R: np.ndarray, Z: np.ndarray,
    out: np.ndarray, Jh: np.ndarray, Jw: np.ndarray, jac: bool, heat_w: float,
) -> None:  # fmt: skip
    """AcausalHydraulics._eval: the hydraulic states' derivatives into out; with jac their
    derivatives by the hydraulic states (Jh, zeroed) and by the shaft speeds (Jw, zeroed)."""
    misc = AL.H_MISC
    nn = section(Z, AL.S_NODE)[1]
    ns = Z[misc, AL.M_NS]
    ix0, ie0, iq0, it = Z[misc, AL.M_IX0], Z[misc, AL.M_IE0], Z[misc, AL.M_IQ0], Z[misc, AL.M_IT]
    n = w.shape[0]
    p = h[:nn]
    Q = np.zeros(nn)
    tank = np.zeros(1)  # what flows to the sump, m³/s
    if jac:
        dQ = np.zeros((nn, ns))
        dQw = np.zeros((nn, n))
        dtank = np.zeros(ns)
    else:
        dQ, dQw, dtank = np.zeros((1, 1)), np.zeros((1, 1)), np.zeros(1)
    pump_geo = 0.0

    r0, npump = section(Z, AL.S_PUMP)
    for j in range(npump):
        row = r0 + j
        s, o = Z[row, AL.PUMP_SHAFT], Z[row, AL.PUMP_OUT]
        share, per_rad = R[row, AL.PUMP_SHARE], R[row, AL.PUMP_FLOW]
        gap = pump_leak[j]
        geo = pump_flow(share, per_rad, w[s])
        leak = share * (gap * p[o])
        pump_geo += geo
        heat_w += pump_torque(R[row, AL.PUMP_TORQUE], p[o]) * w[s]  # all of it, as heat
        Q[o] += geo - leak
        tank[0] += leak
        if jac:
            dQ[o, o] -= share * gap
            dQw[o, s] += share * per_rad
            dtank[o] += share * gap
            Jw[iq0, s] += share * per_rad

    r0, norf = section(Z, AL.S_ORIFICE)
    for j in range(norf):
        row = r0 + j
        a, b = Z[row, AL.ORF_A], Z[row, AL.ORF_B]
        pa = 0.0 if a < 0 else p[a]
        pb = 0.0 if b < 0 else p[b]
        q, dq = _orifice(R, R[row, AL.ORF_AREA], pa - pb)
        _flow(a, b, q, dq, -dq, Q, tank, dQ, dtank, jac)

    r0, nreg = section(Z, AL.S_REGULATOR)
    for j in range(nreg):
        row = r0 + j
        o, pil = Z[row, AL.REG_NODE], Z[row, AL.REG_PILOT]
        gain, band, area_max = R[row, AL.REG_GAIN], R[row, AL.REG_BAND], R[row, AL.REG_AREA]
        p_max = R[row, AL.REG_P_MAX]
        pset = regulator_setpoint(p[pil], R[row, AL.REG_P0], gain, p_max)
        sat = pset >= p_max
        uu = 0.5 + (p[o] - pset) / band  # half open at the set point
        s_open, ds = spool_edge(uu, EDGE_SMOOTHING)
        area = area_max * s_open
        q, dq = _orifice(R, area, p[o])
        _drain(o, q, dq, Q, tank, dQ, dtank, jac)
        if jac:
            dqdu = q / area * area_max * ds
            dQ[o, o] -= dqdu / band
            dtank[o] += dqdu / band
            if not sat:
                dQ[o, pil] += dqdu * gain / band
                dtank[pil] -= dqdu * gain / band

    r0, nval = section(Z, AL.S_VALVE)
    for j in range(nval):
        row = r0 + j
        pil = Z[row, AL.VAL_PILOT]
        if pil >= 0:
            pset = piloted_setpoint(p[pil], R[row, AL.VAL_GAIN], R[row, AL.VAL_OFFSET])
            dset = R[row, AL.VAL_GAIN]
        else:
            pset, dset = R[row, AL.VAL_SET], 0.0
        _three_way(
            Z[row, AL.VAL_SUPPLY], Z[row, AL.VAL_OUT], pset, pil, dset, R[row, AL.VAL_BAND],
            R[row, AL.VAL_AREA], p, R, Q, tank, dQ, dtank, jac,
        )  # fmt: skip

    r0, neds = section(Z, AL.S_EDS)
    u_eds = Z[misc, AL.M_U_EDS]
    for k in range(neds):
        row = r0 + k
        j = ie0 + k
        pcmd = h[j]
        stuck = R[row, AL.EDS_STUCK]
        # a stuck spool holds its stuck set point; the lag behind it runs on regardless
        free = math.isnan(stuck)
        _three_way(
            Z[row, AL.EDS_SUPPLY], Z[row, AL.EDS_OUT], pcmd if free else stuck,
            j if free else -1, 1.0 if free else 0.0, R[row, AL.EDS_BAND], R[row, AL.EDS_AREA],
            p, R, Q, tank, dQ, dtank, jac,
        )  # fmt: skip
        target = eds_setpoint(
            u[u_eds + k], R[row, AL.EDS_I_LOW], R[row, AL.EDS_I_HIGH], R[row, AL.EDS_P_MAX],
            Z[row, AL.EDS_RISING] == 1,
        )  # fmt: skip
        lag = R[row, AL.EDS_LAG]
        out[j] = (target - pcmd) / lag
        if jac:
            Jh[j, j] = -1.0 / lag

    r0, ncyl = section(Z, AL.S_CYL)
    W = _routing(u, R, Z, ncyl, nn)
    ex_area = R[misc, AL.O_EX_AREA]
    pl2 = R[misc, AL.O_PL2]
    kc = R[misc, AL.O_CD]
    sq = R[misc, AL.O_SQ]
    dVdt = np.zeros(nn)
    for c in range(ncyl):
        row = r0 + c
        node = Z[row, AL.CYL_NODE]
        feed_area = R[row, AL.CYL_FEED_AREA]
        r_lam = cyl_p[c, 1]
        k_feed = kc * feed_area * sq
        feed = Z[row, AL.CYL_FEED]
        if feed >= 0:
            q, dq = passage_flow(k_feed, pl2, r_lam, p[feed] - p[node])
            _flow(feed, node, q, dq, -dq, Q, tank, dQ, dtank, jac)
        else:
            routed = 0.0
            for src in range(nn):
                wgt = W[c, src]
                if wgt > 0.0:
                    q, dq = passage_flow(k_feed, pl2, r_lam, p[src] - p[node])
                    _flow(src, node, wgt * q, wgt * dq, -wgt * dq, Q, tank, dQ, dtank, jac)
                    routed += wgt
            ex = 1.0 - routed
            if ex > 1e-12:
                q, dq = _orifice(R, ex_area, p[node])
                _drain(node, ex * q, ex * dq, Q, tank, dQ, dtank, jac)
        leakage = cyl_p[c, 0]
        _drain(node, leakage * p[node], leakage, Q, tank, dQ, dtank, jac)
        ixc = ix0 + c
        x = h[ixc]
        pcf, dpcf = 0.0, 0.0
        cf = Z[row, AL.CYL_CF_SHAFT]
        if cf >= 0:
            pcf, dpcf = centrifugal_pressure(R[row, AL.CYL_CF], w[cf])
        area, damping = R[row, AL.CYL_AREA], R[row, AL.CYL_DAMPING]
        load, dload = piston_load(
            x, R[row, AL.CYL_F0], R[row, AL.CYL_K], R[row, AL.CYL_STROKE], R[row, AL.CYL_K_PACK]
        )
        xdot = (area * (p[node] + pcf) - load) / damping
        out[ixc] = xdot
        dVdt[node] = area * xdot
        if jac:
            Jh[ixc, ixc] = -dload / damping
            Jh[ixc, node] = area / damping
            if cf >= 0:
                Jw[ixc, cf] = area * dpcf / damping

    air, poly, e_oil = R[misc, AL.O_AIR], R[misc, AL.O_POLY], R[misc, AL.O_E_OIL]
    rn = section(Z, AL.S_NODE)[0]
    for i in range(nn):
        vol = R[rn + i, AL.NODE_V]
        c = -1
        if vol == 0.0:
            c = Z[rn + i, AL.NODE_CYL]
            cr = r0 + c
            vol = R[cr, AL.CYL_DEAD] + R[cr, AL.CYL_AREA] * h[ix0 + c]
        E, dE = bulk_modulus(p[i], air, poly, e_oil)
        net_in = Q[i] - dVdt[i]
        out[i] = E / vol * net_in
        if jac:
            ev = E / vol
            for col in range(ns):
                Jh[i, col] = ev * dQ[i, col]
            Jh[i, i] += dE / vol * net_in
            if c >= 0:
                cr = r0 + c
                area = R[cr, AL.CYL_AREA]
                ixc = ix0 + c
                # dV/dt = A·xdot: its derivatives come from the piston row
                eva = E / vol * area
                for col in range(ns):
                    Jh[i, col] -= eva * Jh[ixc, col]
                Jh[i, ixc] -= E * net_in * area / (vol * vol)
                for col in range(n):
                    Jw[i, col] = ev * (dQw[i, col] - area * Jw[ixc, col])
            else:
                for col in range(n):
                    Jw[i, col] = ev * dQw[i, col]
    out[iq0] = pump_geo
    out[iq0 + 1] = tank[0]
    if Z[misc, AL.M_THERMAL] == 1:
        out[it] = thermal_rate(
            heat_w, h[it], R[misc, AL.O_HEAT_C], R[misc, AL.O_COOLER_G], R[misc, AL.O_COOLANT]
        )
        if jac:
            Jh[it, it] = -R[misc, AL.O_COOLER_G] / R[misc, AL.O_HEAT_C]
    else:
        out[it] = 0.0
    if jac:
        for col in range(ns):
            Jh[iq0 + 1, col] = dtank[col]


# -- entry points --------------------------------------------------------------------------------
# A flag handed to a called helper is spelled bool(0) or bool(1): a literal True or False would
# compile that helper again for each (numba specialises a call on its literal arguments).


@kernel
def rhs(
    t: float, y: np.ndarray, u: np.ndarray, A: np.ndarray, B: np.ndarray, st: np.ndarray,
    R: np.ndarray, Z: np.ndarray, MU: np.ndarray, TAB: np.ndarray,
    out: np.ndarray,
) -> None:  # fmt: skip
    """Simulator._rhs of the plant (no work states): dy/dt into out."""
    n = Z[AL.H_MISC, AL.M_N]
    nl, nf = section(Z, AL.S_LOAD)[1], section(Z, AL.S_FRICTION)[1]
    h = y[2 * n :]
    flat = MU.reshape(MU.size)
    cyl_p, pump_leak, fr_p = _oil(h[Z[AL.H_MISC, AL.M_IT]], R, Z, MU)
    fn = _normal_forces(h, u, R, Z)
    F, p_l, p_f = np.empty(n), np.empty(nl), np.empty(nf)
    p_oil = _drivetrain(y, u, B, st, fn, fr_p, R, Z, flat, TAB, F, p_l, p_f)[1]
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += A[i, j] * F[j]
        out[i] = s
        out[n + i] = y[i]
    _hydraulics(
        t, y[:n], h, u, cyl_p, pump_leak, R, Z, out[2 * n :], np.zeros((1, 1)),
        np.zeros((1, 1)), bool(0), p_oil,
    )  # fmt: skip


@njit(error_model="numpy")
def _evaluate_one(
    y: np.ndarray, u: np.ndarray, A: np.ndarray, B: np.ndarray, st: np.ndarray,
    R: np.ndarray, Z: np.ndarray, MU: np.ndarray, TAB: np.ndarray,
    a: np.ndarray, lam: np.ndarray, tau: np.ndarray, cap: np.ndarray, power: np.ndarray,
    full: bool,
) -> None:  # fmt: skip
    """evaluate's work (one state); not full: the multipliers and capacities alone."""
    n = Z[AL.H_MISC, AL.M_N]
    r0, nf = section(Z, AL.S_FRICTION)
    nl = section(Z, AL.S_LOAD)[1]
    nc = section(Z, AL.S_CON)[1]
    h = y[2 * n :]
    flat = MU.reshape(MU.size)
    fr_p = _oil(h[Z[AL.H_MISC, AL.M_IT]], R, Z, MU)[2]
    fn = _normal_forces(h, u, R, Z)
    F, p_l, p_f = np.empty(n), np.empty(nl), np.empty(nf)
    power[0], power[1] = _drivetrain(y, u, B, st, fn, fr_p, R, Z, flat, TAB, F, p_l, p_f)
    if full:
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += A[i, j] * F[j]
            a[i] = s
    for r in range(B.shape[0]):
        s = 0.0
        for j in range(n):
            s += B[r, j] * F[j]
        lam[r] = s
    row_of = nc
    for k in range(nf):
        row = r0 + k
        md = st[k]
        free = st[nf + k] == 1
        if md == STUCK:
            tau[k] = lam[row_of]
            row_of += 1
            cap[k] = _capacity(R, Z, flat, fr_p, k, row, free, fn[k], u)
        elif full:
            ea, eb = Z[row, AL.FR_A], Z[row, AL.FR_B]
            w_rel = y[eb] - (y[ea] if ea >= 0 else 0.0)
            tau[k] = _slip_torque(R, Z, flat, fr_p, k, row, w_rel, md, free, fn[k], u)
            cap[k] = _capacity(R, Z, flat, fr_p, k, row, free, fn[k], u)


@kernel
def evaluate(
    y: np.ndarray, u: np.ndarray, A: np.ndarray, B: np.ndarray, st: np.ndarray,
    R: np.ndarray, Z: np.ndarray, MU: np.ndarray, TAB: np.ndarray,
    a: np.ndarray, lam: np.ndarray, tau: np.ndarray, cap: np.ndarray, power: np.ndarray,
    full: bool,
) -> None:  # fmt: skip
    """Simulator._evaluate and element_torques at one state: the accelerations a, the
    multipliers lam (fixed constraints, then the stuck elements), every element's torque tau
    (MSL sign) and holding capacity cap (FrictionElement.tau0_max with its free flag), and
    power = [the meshes' dissipated power, what warms the oil]. Not full (the breakaway
    events): lam, power, and tau and cap of the stuck elements only."""
    _evaluate_one(y, u, A, B, st, R, Z, MU, TAB, a, lam, tau, cap, power, full)


@kernel
def evaluate_rows(
    Y: np.ndarray, U: np.ndarray, A: np.ndarray, B: np.ndarray, st: np.ndarray,
    R: np.ndarray, Z: np.ndarray, MU: np.ndarray, TAB: np.ndarray,
    a: np.ndarray, lam: np.ndarray, tau: np.ndarray,
) -> None:  # fmt: skip
    """evaluate at every row of Y (states) and U (inputs), all in one mode configuration:
    the accelerations, the fixed constraints' torques and the elements' torques by row."""
    nf = section(Z, AL.S_FRICTION)[1]
    nc = section(Z, AL.S_CON)[1]
    n = A.shape[0]
    ar, lr = np.empty(n), np.empty(B.shape[0])
    tr, cr, pw = np.empty(nf), np.empty(nf), np.empty(2)
    for i in range(Y.shape[0]):
        _evaluate_one(Y[i], U[i], A, B, st, R, Z, MU, TAB, ar, lr, tr, cr, pw, bool(1))
        a[i, :] = ar
        lam[i, :] = lr[:nc]
        tau[i, :] = tr


@njit(error_model="numpy")
def _load_slopes(
    w: np.ndarray, u: np.ndarray, R: np.ndarray, Z: np.ndarray,
    TAB: np.ndarray, dFdw: np.ndarray, dFdphi: np.ndarray,
) -> None:  # fmt: skip
    """Each load's add_jacobian: its torques' derivatives by the speeds and angles."""
    r0, nl = section(Z, AL.S_LOAD)
    for j in range(nl):
        row = r0 + j
        kind, s = Z[row, AL.LD_KIND], Z[row, AL.LD_S0]
        if kind == AL.LOAD_ENGINE:
            _, d_w, d_body, d_wheels = _engine(row, w, u, R, Z, TAB)
            dFdw[s, s] += d_w
            body = Z[row, AL.LD_S1]
            if body >= 0:
                dFdw[s, body] += d_body
                dFdw[s, Z[row, AL.LD_S2]] += d_wheels
        elif kind == AL.LOAD_CONVERTER:
            b = Z[row, AL.LD_S1]
            t0 = Z[row, AL.LD_TAB]
            pp, pt, tp, tt = converter_slopes(
                w[s], w[b], TAB[t0], TAB[t0 + 1], Z[row, AL.LD_N0],
                TAB[t0 + 2], TAB[t0 + 3], Z[row, AL.LD_N1],
            )  # fmt: skip
            dFdw[s, s] -= pp
            dFdw[s, b] -= pt
            dFdw[b, s] += tp
            dFdw[b, b] += tt
        elif kind == AL.LOAD_ROAD:
            dFdw[s, s] += road_load_slope(
                w[s], R[row, AL.ROAD_RADIUS], R[row, AL.ROAD_CW_AREA], R[row, AL.ROAD_RHO]
            )
        elif kind == AL.LOAD_SPRING:
            a, b = s, Z[row, AL.LD_S1]
            for which in range(2):  # the spring on the angles, the damper on the speeds
                x_row = dFdphi if which == 0 else dFdw
                coef = R[row, AL.SPRING_C] if which == 0 else R[row, AL.SPRING_D]
                for side in range(2):
                    i = a if side == 0 else b
                    s_row = 1.0 if side == 0 else -1.0
                    if i < 0:
                        continue
                    x_row[i, b] += s_row * coef
                    if a >= 0:
                        x_row[i, a] -= s_row * coef
        elif kind == AL.LOAD_DRAG:
            dFdw[s, s] += drag_torque(w[s], R[row, AL.DRAG_D1], R[row, AL.DRAG_D2])[1]
        elif kind == AL.LOAD_QUADRATIC:
            dFdw[s, s] += quadratic_torque(
                w[s], R[row, AL.QUAD_TAU], R[row, AL.QUAD_W], Z[row, AL.LD_FLAG] == 1
            )[1]


@njit(error_model="numpy")
def _mesh_loss_map(
    w: np.ndarray,
    B: np.ndarray,
    F: np.ndarray,
    R: np.ndarray,
    Z: np.ndarray,
) -> np.ndarray:
    """Network.mesh_loss_map: d(loss torques)/d(torques) at F, the members that take each
    set's loss held."""
    r0, nc = section(Z, AL.S_CON)
    n = w.shape[0]
    M = np.zeros((n, n))
    dF = np.zeros(n)
    for j in range(nc):
        row = r0 + j
        loss = R[row, AL.CON_LOSS]
        if loss == 0.0:
            continue
        lam = 0.0
        for i in range(n):
            lam += B[j, i] * F[i]
        con = R[row, AL.CON_ROW : AL.CON_ROW + n]
        carrier = Z[row, AL.CON_CARRIER]
        dF[:] = 0.0
        sign = -1.0 if lam < 0.0 else 1.0  # the other members take it: at the sign it has
        mesh_loss(con, n, sign, carrier, loss, w, dF)
        for i in range(n):
            d = sign * dF[i]
            for c in range(n):
                M[i, c] += d * B[j, c]
    return M


@kernel
def jacobian(
    t: float, y: np.ndarray, u: np.ndarray, A: np.ndarray, B: np.ndarray, st: np.ndarray,
    R: np.ndarray, Z: np.ndarray, MU: np.ndarray, TAB: np.ndarray,
    J: np.ndarray,
) -> None:  # fmt: skip
    """Simulator._jac of the plant with AcausalHydraulics.jacobian: the analytic dense
    Jacobian into J (zeroed by the caller)."""
    misc = AL.H_MISC
    n = Z[misc, AL.M_N]
    ih = 2 * n
    ns, it, ix0 = Z[misc, AL.M_NS], Z[misc, AL.M_IT], Z[misc, AL.M_IX0]
    r0, nf = section(Z, AL.S_FRICTION)
    nl = section(Z, AL.S_LOAD)[1]
    c0 = section(Z, AL.S_CYL)[0]
    w, phi, h = y[:n], y[n:ih], y[ih:]
    flat = MU.reshape(MU.size)
    cyl_p, pump_leak, fr_p = _oil(h[it], R, Z, MU)
    fn = _normal_forces(h, u, R, Z)

    dFdw, dFdphi = np.zeros((n, n)), np.zeros((n, n))
    _load_slopes(w, u, R, Z, TAB, dFdw, dFdphi)
    for k in range(nf):
        row = r0 + k
        md = st[k]
        if md == STUCK:
            continue
        free = st[nf + k] == 1
        idle = md == FREE or (free and Z[row, AL.FR_ONE_WAY] == 0)
        ea, eb = Z[row, AL.FR_A], Z[row, AL.FR_B]
        w_rel = w[eb] - (w[ea] if ea >= 0 else 0.0)
        # tau = ±cgeo·fn·mu(|w_rel|) + drag·w_rel: its slope by w_rel through the mu table
        slope = film_drag(w_rel, fr_p[k, 0], fr_p[k, 1])[1]
        slope += 0.0 if idle else _sliding_slope(R, Z, flat, fr_p, k, row, w_rel, md, fn[k], u)
        if slope == 0.0:
            continue
        for side in range(2):
            i = ea if side == 0 else eb
            si = 1.0 if side == 0 else -1.0
            if i < 0:
                continue
            dFdw[i, eb] += si * slope
            if ea >= 0:
                dFdw[i, ea] -= si * slope

    Aeff = A.copy()
    if Z[misc, AL.M_LOSSY] == 1:
        # the losses are linear in the torques at the multipliers B·F (which member takes
        # them fixed): the accelerations are A·(1 + M)·F
        F, p_l, p_f = np.empty(n), np.empty(nl), np.empty(nf)
        _forces(w, phi, u, st, fn, fr_p, R, Z, flat, TAB, F, p_l, p_f)
        _pump_torques(h, R, Z, F)
        IM = _mesh_loss_map(w, B, F, R, Z)
        for i in range(n):
            IM[i, i] += 1.0
        for i in range(n):
            for j in range(n):
                s = 0.0
                for m in range(n):
                    s += A[i, m] * IM[m, j]
                Aeff[i, j] = s
    for i in range(n):
        for j in range(n):
            sw = 0.0
            sp = 0.0
            for m in range(n):
                sw += Aeff[i, m] * dFdw[m, j]
                sp += Aeff[i, m] * dFdphi[m, j]
            J[i, j] = sw
            J[i, n + j] = sp
        J[n + i, i] = 1.0

    # the hydraulics, and how the drivetrain's torques follow the hydraulic states
    Jh, Jw, base = np.zeros((ns, ns)), np.zeros((ns, n)), np.zeros(ns)
    _hydraulics(t, w, h, u, cyl_p, pump_leak, R, Z, base, Jh, Jw, bool(1), 0.0)
    dF_dT = np.zeros(n)
    thermal = Z[misc, AL.M_THERMAL] == 1
    if thermal:
        # how the flows follow the temperature (viscosity), by a difference: the leakages'
        # and passages' equations take it as a parameter, not as a state
        hot = h.copy()
        hot[it] += DT_JAC
        cyl_h, pump_h, fr_h = _oil(hot[it], R, Z, MU)
        up = np.zeros(ns)
        _hydraulics(t, w, hot, u, cyl_h, pump_h, R, Z, up, np.zeros((1, 1)),
                    np.zeros((1, 1)), bool(0), 0.0)  # fmt: skip
        for r in range(it):
            Jh[r, it] = (up[r] - base[r]) / DT_JAC
        # and the drivetrain's torques (the packs' mu and their films' drag), each element
        # free as its cylinder holds it, else by its normal force now
        st_j = st.copy()
        for k in range(nf):
            c = Z[r0 + k, AL.FR_CYL]
            if c >= 0:
                st_j[nf + k] = st[2 * nf + c]
            else:
                st_j[nf + k] = 1 if fn[k] <= 0.0 else 0
        zero = np.zeros(n)
        F_hot, F_base = np.empty(n), np.empty(n)
        p_l, p_f = np.empty(nl), np.empty(nf)
        _forces(w, zero, u, st_j, fn, fr_h, R, Z, flat, TAB, F_hot, p_l, p_f)
        _forces(w, zero, u, st_j, fn, fr_p, R, Z, flat, TAB, F_base, p_l, p_f)
        for i in range(n):
            dF_dT[i] = (F_hot[i] - F_base[i]) / DT_JAC
    for i in range(ns):
        for j in range(ns):
            J[ih + i, ih + j] = Jh[i, j]
        for j in range(n):
            J[ih + i, j] = Jw[i, j]
    # the network's torques by the hydraulic states: pump drive by line pressure, the sliding
    # torque of every engaged element by its piston position
    dF = np.zeros((n, ns))
    rp, npump = section(Z, AL.S_PUMP)
    for j in range(npump):
        dF[Z[rp + j, AL.PUMP_SHAFT], Z[rp + j, AL.PUMP_OUT]] -= R[rp + j, AL.PUMP_TORQUE]
    for k in range(nf):
        row = r0 + k
        c = Z[row, AL.FR_CYL]
        if c < 0:
            continue
        md = st[k]
        cr = c0 + c
        x = h[ix0 + c]
        if st[2 * nf + c] == 1 or x <= R[cr, AL.CYL_STROKE] or (md != FORWARD and md != BACKWARD):
            continue
        if fn[k] <= 0.0:
            continue
        # tau is proportional to the normal force: d tau/dx = tau/F_N · k_pack
        ea, eb = Z[row, AL.FR_A], Z[row, AL.FR_B]
        w_rel = w[eb] - (w[ea] if ea >= 0 else 0.0)
        tau = _sliding(R, Z, flat, fr_p, k, row, w_rel, md, fn[k], u)
        dtau = tau / fn[k] * R[cr, AL.CYL_K_PACK]
        if ea >= 0:
            dF[ea, ix0 + c] += dtau
        dF[eb, ix0 + c] -= dtau
    if thermal:
        for i in range(n):
            dF[i, it] = dF_dT[i]
    for i in range(n):
        for j in range(ns):
            s = 0.0
            for m in range(n):
                s += Aeff[i, m] * dF[m, j]
            J[i, ih + j] = s
