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

All arrays are packed by ``causal_pack.py``; their columns are named in ``causal_layout.py``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from gbtest.mechanics.friction import BACKWARD, FORWARD, FREE, STUCK, W_ZERO
from gbtest.plant import causal_layout as L
from gbtest.plant.causal_layout import out_columns
from gbtest.units import G


@njit(cache=True, inline="always", error_model="numpy")
def _interp(xs: np.ndarray, ys: np.ndarray, n: int, x: float) -> tuple[float, float]:
    """Piecewise-linear y(x) with held ends, and its slope."""
    if x <= xs[0]:
        return ys[0], 0.0
    if x >= xs[n - 1]:
        return ys[n - 1], 0.0
    lo, hi = 0, n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xs[mid] <= x:
            lo = mid
        else:
            hi = mid
    s = (ys[hi] - ys[lo]) / (xs[hi] - xs[lo])
    return ys[lo] + s * (x - xs[lo]), s


@njit(cache=True, inline="always", error_model="numpy")
def _orifice(k: float, pl2: float, dp: float) -> tuple[float, float]:
    r = dp * dp + pl2
    root = math.sqrt(math.sqrt(r))
    return k * dp / root, k * (0.5 * dp * dp + pl2) / (root * r)


@njit(cache=True, inline="always", error_model="numpy")
def _mu(fmu: np.ndarray, k: int, x: float) -> float:
    # linear with linear extrapolation (MSL v4.0)
    n = int(fmu[k, L.MU_N])
    if n == 1:
        return float(fmu[k, L.MU_MU])
    i = 0
    while i < n - 2 and x > fmu[k, L.MU_W + i + 1]:
        i += 1
    w0, w1 = fmu[k, L.MU_W + i], fmu[k, L.MU_W + i + 1]
    m0, m1 = fmu[k, L.MU_MU + i], fmu[k, L.MU_MU + i + 1]
    return float(m0 + (m1 - m0) * (x - w0) / (w1 - w0))


@njit(cache=True, error_model="numpy")
def run_steps(
    nsteps: int,
    h: float,
    step0: int,
    # state (updated in place)
    w: np.ndarray,
    phi: np.ndarray,
    modes: np.ndarray,
    xcyl: np.ndarray,
    pcmd: np.ndarray,
    pnode: np.ndarray,
    pcyl: np.ndarray,  # chamber pressures at the end of the last step (Pa)
    inputs: np.ndarray,  # per step: L.IN_* columns, the EDS currents, the MV commands
    # mechanics
    A_all: np.ndarray,
    B_all: np.ndarray,
    P_all: np.ndarray,
    G_all: np.ndarray,
    nc: int,
    # the model, packed (columns in causal_layout)
    fint: np.ndarray,
    freal: np.ndarray,
    fmu: np.ndarray,
    eng_i: np.ndarray,
    eng_r: np.ndarray,
    eng_tab: np.ndarray,
    conv_i: np.ndarray,
    conv_tab: np.ndarray,
    veh_i: np.ndarray,
    veh_r: np.ndarray,
    sd_i: np.ndarray,
    sd_r: np.ndarray,
    pump_i: np.ndarray,
    pump_r: np.ndarray,
    ops_i: np.ndarray,
    ops_r: np.ndarray,
    eds_r: np.ndarray,
    cyl_i: np.ndarray,
    cyl_r: np.ndarray,
    route: np.ndarray,
    mv_r: np.ndarray,
    mv_s: np.ndarray,  # the shift valves' state (updated in place)
    pl2: float,
    out: np.ndarray,  # [nsteps, nout]
    out_stride: int,
    out_phase: int,  # steps since the last output instant when the call starts
    unsettled: np.ndarray,  # [1]: steps whose mode iteration ran out
    frozen: bool = False,  # hydraulics only: speeds, angles and modes held, nothing recorded
) -> None:
    n = w.shape[0]
    nf = modes.shape[0]
    ncyl = xcyl.shape[0]
    nnode = pnode.shape[0]
    nmv = mv_r.shape[0]
    ne = eds_r.shape[0]
    F = np.zeros(n)
    a = np.zeros(n)
    lam = np.zeros(nc + nf)
    fn = np.zeros(nf)
    wn = np.zeros(n)
    Ft = np.zeros(n)  # loads plus sliding friction torques
    W = np.zeros((ncyl, nnode))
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
    c_nodes, c_cyl, c_shafts, c_mvs, c_elements, c_constraints, _ = out_columns(
        nnode, ncyl, n, nmv, nf, nc
    )
    for step in range(nsteps):
        t = (step0 + step) * h  # from the step count: chunked runs stay bit-identical
        pedal = inputs[step, L.IN_PEDAL]
        t_req = inputs[step, L.IN_T_REQUEST]
        brake = inputs[step, L.IN_BRAKE]
        grade = inputs[step, L.IN_GRADE]
        sel = int(inputs[step, L.IN_SELECTOR] + 0.5)

        # --- line: the most the pump's delivery sustains ---------------------------------
        # Quasi-static flow balance at the line node: the pump delivers
        # share·(D/2π·w − L_pump·p); it leaves through the drains, k_drain·√p (the laminar
        # part of the orifice law is left out: p ≫ p_laminar), and the cylinder seals. The
        # regulator only spills what is left, so the line cannot exceed the root p_sus of
        #     share·D/2π·w = (share·L_pump + g_seal)·p + k_drain·√p,
        # with the seals as a conductance on the line, g_seal = Σ L_c·p_c / p_line at the last
        # step: linearly implicit, so that a leaking cylinder that draws more as the line
        # rises cannot make it oscillate from step to step (the loop gain stays below 1).
        share = pump_r[L.PUMP_SHARE]
        q_pump = share * pump_r[L.PUMP_DISPLACEMENT] * w[pump_i[L.PUMP_SHAFT]]
        a_l = share * pump_r[L.PUMP_LEAKAGE] + q_seal / max(pnode[line], p_laminar)
        if q_pump >= a_l * pump_r[L.PUMP_P_MAX] + pump_r[L.PUMP_Q_DRAIN_MAX]:
            p_sus = math.inf  # it sustains even the regulator's maximum (the common case)
        elif q_pump <= 0.0:
            p_sus = 0.0
        else:
            # √p = 2q/(k + sqrt(k² + 4aq)): the root of a·s² + k·s = q without cancellation
            k_d = pump_r[L.PUMP_K_DRAIN]
            den = k_d + math.sqrt(k_d * k_d + 4.0 * a_l * q_pump)
            p_sus = (2.0 * q_pump / den) ** 2 if den > 0.0 else math.inf

        # --- valves: command and supply give the output pressure ----------------------
        for k in range(ne):
            i_low, i_high = eds_r[k, L.EDS_I_LOW], eds_r[k, L.EDS_I_HIGH]
            frac = (inputs[step, L.IN_EDS + k] - i_low) / (i_high - i_low)
            frac = min(max(frac, 0.0), 1.0)
            rising = eds_r[k, L.EDS_RISING] > 0.5
            target = eds_r[k, L.EDS_P_MAX] * (frac if rising else 1.0 - frac)
            pcmd[k] = target + (pcmd[k] - target) * eds_r[k, L.EDS_DECAY]
        for o in range(ops_i.shape[0]):
            kind, node = ops_i[o, L.OP_KIND], ops_i[o, L.OP_OUT]
            sup, pil = ops_i[o, L.OP_SUPPLY], ops_i[o, L.OP_PILOT]
            if kind == L.OP_REGULATOR:  # p0 + gain * p(pilot), at most p_max
                p0, gain, p_max = ops_r[o, L.OPR_P0], ops_r[o, L.OPR_GAIN], ops_r[o, L.OPR_P_MAX]
                pnode[node] = min(p0 + gain * pnode[pil], p_max)
                if node == line:
                    pnode[node] = min(pnode[node], p_sus)
            elif kind == L.OP_REDUCING:  # fixed set point
                pnode[node] = min(ops_r[o, L.OPR_SET], pnode[sup])
            elif kind == L.OP_PILOTED:  # gain * p(pilot) + offset
                gain, offset = ops_r[o, L.OPR_GAIN], ops_r[o, L.OPR_OFFSET]
                pnode[node] = min(max(gain * pnode[pil] + offset, 0.0), pnode[sup])
            else:  # EDS: lagged set point (or where a stuck spool holds), limited by its supply
                ke = int(ops_r[o, L.OPR_EDS])
                stuck = eds_r[ke, L.EDS_STUCK]
                p_set = pcmd[ke] if math.isnan(stuck) else stuck
                pnode[node] = min(max(p_set, 0.0), pnode[sup])

        # --- shift valves: routing weights from the MV positions -------------------------
        # MV valves: dead time after a command change, then a linear travel
        same = sel == last_sel
        for j in range(nmv):
            cmd = 1.0 if inputs[step, L.IN_EDS + ne + j] > 0.5 else 0.0
            if cmd != mv_s[j, L.MVS_TARGET]:
                mv_s[j, L.MVS_TARGET] = cmd
                delay = mv_r[j, L.MV_ON_DELAY] if cmd > 0.5 else mv_r[j, L.MV_OFF_DELAY]
                mv_s[j, L.MVS_START] = t + delay
            # a stuck spool sits where it sticks; the solenoid's target and dead time run on,
            # so that freed it travels on from there
            stuck = mv_r[j, L.MV_STUCK]
            if not math.isnan(stuck):
                mv_s[j, L.MVS_POSITION] = stuck
            mj = mv_s[j, L.MVS_POSITION]
            if mj != mpos[j]:
                same = False
            mpos[j] = mj
            moving = t + h - max(t, mv_s[j, L.MVS_START])
            if moving > 0.0 and mj != mv_s[j, L.MVS_TARGET] and math.isnan(stuck):
                dm = moving / mv_r[j, L.MV_TRAVEL]
                if mv_s[j, L.MVS_TARGET] > mj:
                    mv_s[j, L.MVS_POSITION] = min(mj + dm, 1.0)
                else:
                    mv_s[j, L.MVS_POSITION] = max(mj - dm, 0.0)
        if same:
            pass  # the valves have not moved: the weights stand
        elif sel != L.SEL_D:
            W[:, :] = 0.0
            for c in range(ncyl):
                if route[sel, c] >= 0:
                    W[c, route[sel, c]] = 1.0
        else:
            W[:, :] = 0.0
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
        last_sel = sel

        # --- cylinders: point-implicit piston update ---------------------------------------
        q_seal = 0.0  # summed again at the new chamber pressures, for the next step's line
        for c in range(ncyl):
            area, f0, kspr = cyl_r[c, L.CYL_AREA], cyl_r[c, L.CYL_F0], cyl_r[c, L.CYL_K]
            stroke, kpack = cyl_r[c, L.CYL_STROKE], cyl_r[c, L.CYL_K_PACK]
            leak, kfeed = cyl_r[c, L.CYL_LEAK], cyl_r[c, L.CYL_K_FEED]
            cfc, kex = cyl_r[c, L.CYL_CF], cyl_r[c, L.CYL_K_EXHAUST]
            pcf = 0.0
            if cyl_i[c, L.CYL_CF_SHAFT] >= 0:
                wc = w[cyl_i[c, L.CYL_CF_SHAFT]]
                pcf = cfc * wc * wc
            x = xcyl[c]
            kx = kspr
            fp = 0.0
            if x > stroke:
                fp = kpack * (x - stroke)
                kx += kpack
            elif x < 0.0:
                fp = kpack * x
                kx += kpack
            p = (f0 + kspr * x + fp) / area - pcf
            dpdx = kx / area
            q = -leak * p
            dq = -leak
            routed = 0.0
            if cyl_i[c, L.CYL_FEED] >= 0:
                qq, dd = _orifice(kfeed, pl2, pnode[cyl_i[c, L.CYL_FEED]] - p)
                q += qq
                dq -= dd
            else:
                for nd in range(nnode):
                    wgt = W[c, nd]
                    if wgt > 0.0:
                        qq, dd = _orifice(kfeed, pl2, pnode[nd] - p)
                        q += wgt * qq
                        dq -= wgt * dd
                        routed += wgt
                ex = 1.0 - routed
                if ex > 1e-12:
                    qq, dd = _orifice(kex, pl2, p)
                    q -= ex * qq
                    dq -= ex * dd
            f = q / area
            fd = dq * dpdx / area
            xcyl[c] = x + h * f / (1.0 - h * fd)
            x = xcyl[c]
            fp = kpack * (x - stroke) if x > stroke else (kpack * x if x < 0.0 else 0.0)
            pcyl[c] = (f0 + kspr * x + fp) / area - pcf
            q_seal += leak * max(pcyl[c], 0.0)
        if frozen:
            continue  # the drivetrain stands still in time: a start settles its valves

        # --- normal forces ------------------------------------------------------------------
        for k in range(nf):
            src, idx = fint[k, L.FI_SOURCE], fint[k, L.FI_SOURCE_INDEX]
            if src == L.SRC_CYLINDER:
                x = xcyl[idx]
                st = cyl_r[idx, L.CYL_STROKE]
                fn[k] = cyl_r[idx, L.CYL_K_PACK] * (x - st) if x > st else 0.0
            elif src == L.SRC_BRAKE:
                fn[k] = freal[k, L.FR_FN_MAX] * brake
            else:
                fn[k] = freal[k, L.FR_FN_MAX] * math.cos(math.atan(grade))

        # --- drivetrain loads -------------------------------------------------------------
        F[:] = 0.0
        es = eng_i[L.ENG_SHAFT]
        we = w[es]
        full_x, full_y = eng_tab[L.ENG_TAB_FULL], eng_tab[L.ENG_TAB_FULL + 1]
        drag_x, drag_y = eng_tab[L.ENG_TAB_DRAG], eng_tab[L.ENG_TAB_DRAG + 1]
        ped_x, ped_y = eng_tab[L.ENG_TAB_PEDAL], eng_tab[L.ENG_TAB_PEDAL + 1]
        if we < eng_r[L.ENG_W_STALL]:
            te = _interp(drag_x, drag_y, eng_i[L.ENG_N_DRAG], we)[0] if we > 0.0 else 0.0
        else:
            full = _interp(full_x, full_y, eng_i[L.ENG_N_FULL], we)[0]
            drag = _interp(drag_x, drag_y, eng_i[L.ENG_N_DRAG], we)[0]
            span = full - drag
            driver = drag + _interp(ped_x, ped_y, eng_i[L.ENG_N_PEDAL], pedal)[0] * span
            gov = eng_r[L.ENG_K_IDLE] * (eng_r[L.ENG_W_IDLE] - we)
            gov = min(max(gov, 0.0), span)
            te = min(max(driver, drag + gov), max(t_req, drag))
        F[es] += te
        cap_x, cap_y = conv_tab[L.CONV_TAB_CAPACITY], conv_tab[L.CONV_TAB_CAPACITY + 1]
        tr_x, tr_y = conv_tab[L.CONV_TAB_RATIO], conv_tab[L.CONV_TAB_RATIO + 1]
        n_cap, n_tr = conv_i[L.CONV_N_CAPACITY], conv_i[L.CONV_N_RATIO]
        wp, wt = w[conv_i[L.CONV_IMPELLER]], w[conv_i[L.CONV_TURBINE]]
        tp, tt = 0.0, 0.0
        if wp > 0.0 or wt > 0.0:
            if wt <= wp:
                sr = max(wt, 0.0) / wp
                tp = _interp(cap_x, cap_y, n_cap, sr)[0] * wp * wp
                tt = _interp(tr_x, tr_y, n_tr, sr)[0] * tp
            else:
                sr = max(wp, 0.0) / wt
                tp = -_interp(cap_x, cap_y, n_cap, sr)[0] * wt * wt
                tt = tp
        F[conv_i[L.CONV_IMPELLER]] -= tp
        F[conv_i[L.CONV_TURBINE]] += tt
        vs = veh_i[L.VEH_SHAFT]
        radius, rho, cw = veh_r[L.VEH_RADIUS], veh_r[L.VEH_RHO_AIR], veh_r[L.VEH_CW_AREA]
        v = w[vs] * radius
        F[vs] -= (
            0.5 * rho * cw * v * abs(v) + veh_r[L.VEH_MASS] * G * math.sin(math.atan(grade))
        ) * radius
        for s in range(sd_i.shape[0]):
            ia, ib = sd_i[s, L.SD_A], sd_i[s, L.SD_B]
            pa = phi[ia] if ia >= 0 else 0.0
            wa = w[ia] if ia >= 0 else 0.0
            c_sd, d_sd, phi0 = sd_r[s, L.SD_C], sd_r[s, L.SD_D], sd_r[s, L.SD_PHI_REL0]
            tau = c_sd * (phi[ib] - pa - phi0) + d_sd * (w[ib] - wa)
            if ia >= 0:
                F[ia] += tau
            F[ib] -= tau
        F[pump_i[L.PUMP_SHAFT]] -= pump_r[L.PUMP_TORQUE] * pnode[pump_i[L.PUMP_NODE]]

        # --- friction modes and the step ------------------------------------------------------
        changed = False
        for k in range(nf):
            if fint[k, L.FI_ONE_WAY] == 0:  # clutch / brake
                if fn[k] <= 0.0:
                    if modes[k] != FREE:
                        modes[k] = FREE
                        changed = True
                elif modes[k] == FREE:
                    ia, ib = fint[k, L.FI_A], fint[k, L.FI_B]
                    wr = w[ib] - (w[ia] if ia >= 0 else 0.0)
                    modes[k] = FORWARD if wr > W_ZERO else (BACKWARD if wr < -W_ZERO else STUCK)
                    changed = True
        broke = 0
        settled = False
        for _it in range(2 * nf + 2):
            cfg = 0
            for k in range(nf):
                if modes[k] == STUCK:
                    cfg |= 1 << k
            for i in range(n):
                Ft[i] = F[i]
            for k in range(nf):
                md = modes[k]
                if md in (FORWARD, BACKWARD):
                    ia, ib = fint[k, L.FI_A], fint[k, L.FI_B]
                    wr = w[ib] - (w[ia] if ia >= 0 else 0.0)
                    if md == FORWARD:
                        tau = freal[k, L.FR_CGEO] * fn[k] * _mu(fmu, k, wr)
                    else:
                        tau = -freal[k, L.FR_CGEO] * fn[k] * _mu(fmu, k, -wr)
                    if fn[k] <= 0.0:
                        tau = 0.0
                    if ia >= 0:
                        Ft[ia] += tau
                    Ft[ib] -= tau
            Am = A_all[cfg]
            for i in range(n):
                s_ = 0.0
                for j in range(n):
                    s_ += Am[i, j] * Ft[j]
                a[i] = s_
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
                continue
            # the most overloaded stuck element breaks away
            Bm = B_all[cfg]
            best, kbest, dbest = 1.0, -1, 0
            for k in range(nf):
                if modes[k] != STUCK or (broke >> k) & 1:
                    continue
                r = nc + k
                s_ = 0.0
                for j in range(n):
                    s_ += Bm[r, j] * Ft[j]
                lam[r] = s_
                peak, cgeo, low = freal[k, L.FR_PEAK], freal[k, L.FR_CGEO], freal[k, L.FR_LOW]
                cap = peak * _mu(fmu, k, 0.0) * cgeo * max(fn[k], 0.0)
                if fint[k, L.FI_ONE_WAY] == 1:
                    cap = max(cap, low) if fn[k] > 0.0 else low
                    ratio = s_ / cap if cap > 0.0 else (1e30 if s_ > 0.0 else 0.0)
                    d = FORWARD
                else:
                    ratio = abs(s_) / cap if cap > 0.0 else 1e30
                    d = FORWARD if s_ > 0.0 else BACKWARD
                if ratio > best:
                    best, kbest, dbest = ratio, k, d
            if kbest >= 0:
                modes[kbest] = dbest
                broke |= 1 << kbest
                changed = True
                continue
            settled = True
            break
        if not settled:
            unsettled[0] += 1
        for i in range(n):
            wn[i] = w[i] + h * a[i]
        if changed:
            # onto the constraints of the new configuration
            Pm, Gm = P_all[cfg], G_all[cfg]
            for r in range(nc + nf):
                s_ = 0.0
                for j in range(n):
                    s_ += Gm[r, j] * wn[j]
                g[r] = s_
            for i in range(n):
                s_ = 0.0
                for r in range(nc + nf):
                    s_ += Pm[i, r] * g[r]
                wn[i] -= s_
        for i in range(n):
            w[i] = wn[i]
            phi[i] += h * w[i]

        # --- record -------------------------------------------------------------------------
        if (step + 1 + out_phase) % out_stride == 0 and row < out.shape[0]:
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
            Bm = B_all[cfg]
            for k in range(nf):
                md = modes[k]
                ia, ib = fint[k, L.FI_A], fint[k, L.FI_B]
                wr = w[ib] - (w[ia] if ia >= 0 else 0.0)
                if md == STUCK:
                    s_ = 0.0
                    for j in range(n):
                        s_ += Bm[nc + k, j] * Ft[j]
                    tau = s_
                elif md == FORWARD:
                    tau = freal[k, L.FR_CGEO] * max(fn[k], 0.0) * _mu(fmu, k, wr)
                elif md == BACKWARD:
                    tau = -freal[k, L.FR_CGEO] * max(fn[k], 0.0) * _mu(fmu, k, -wr)
                else:
                    tau = 0.0
                col = c_elements + L.OUT_ELEMENT_WIDTH * k
                out[row, col + L.OUT_ELEMENT_MODE] = md
                out[row, col + L.OUT_ELEMENT_TAU] = tau
            for r in range(nc):
                s_ = 0.0
                for j in range(n):
                    s_ += Bm[r, j] * Ft[j]
                out[row, c_constraints + r] = s_
            row += 1
