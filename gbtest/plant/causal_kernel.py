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

All arrays are prepared by ``causal.py``; the layout of each is documented there.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from gbtest.mechanics.friction import BACKWARD, FORWARD, FREE, STUCK, W_ZERO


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
    # fmu[k] = [n, w0..w7, mu0..mu7]; linear with linear extrapolation (MSL v4.0)
    n = int(fmu[k, 0])
    if n == 1:
        return float(fmu[k, 9])
    i = 0
    while i < n - 2 and x > fmu[k, 1 + i + 1]:
        i += 1
    w0, w1 = fmu[k, 1 + i], fmu[k, 2 + i]
    m0, m1 = fmu[k, 9 + i], fmu[k, 10 + i]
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
    # inputs per step: pedal, T_request, brake, grade, selector, i/EDS...
    inputs: np.ndarray,
    # mechanics
    A_all: np.ndarray,
    B_all: np.ndarray,
    P_all: np.ndarray,
    G_all: np.ndarray,
    nc: int,
    fint: np.ndarray,  # per element: a, b, one_way, source kind, source index
    freal: np.ndarray,  # per element: cgeo, peak, fn_max, low capacity
    fmu: np.ndarray,
    eng_i: np.ndarray,  # shaft, n_full, n_drag, n_pedal
    eng_r: np.ndarray,  # w_idle, k_idle, w_stall
    eng_tab: np.ndarray,  # [6, 32]: full x,y, drag x,y, pedal x,y
    conv_i: np.ndarray,  # impeller, turbine, n_cap, n_tr
    conv_tab: np.ndarray,  # [4, 32]: cap x,y, tr x,y
    veh_i: np.ndarray,  # shaft
    veh_r: np.ndarray,  # mass, radius, cw*A, rho
    sd_i: np.ndarray,  # [nsd, 2] a, b
    sd_r: np.ndarray,  # [nsd, 3] c, d, phi_rel0
    pump_i: np.ndarray,  # shaft, line node
    pump_r: np.ndarray,  # torque/Pa, m³/rad, leakage, share, k_drain, k_drain·√p_max, p_max
    # hydraulics
    ops_i: np.ndarray,  # [nops, 4] kind, out, supply, pilot
    ops_r: np.ndarray,  # [nops, 4] p0/set, gain, p_max/offset, eds index
    eds_r: np.ndarray,  # [ne, 6] rising, i_low, i_high, p_max, decay exp(-h/tau), stuck (Pa|NaN)
    cyl_i: np.ndarray,  # [ncyl, 2] fixed feed node (-1 routed), centrifugal shaft (-1 none)
    cyl_r: np.ndarray,  # [ncyl, 9] area, F0, k, stroke, k_pack, leak, k_feed, cf coef, k_ex
    route: np.ndarray,  # [4 + 2^nmv, ncyl] channel node or -1 (rows P R N D..., D by MV bits)
    mv_r: np.ndarray,  # [nmv, 4] pull-in delay, drop-out delay, travel (s), stuck (0..1|NaN)
    mv_s: np.ndarray,  # [nmv, 3] state: position, target, start of the motion (s)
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
    line = pump_i[1]
    p_laminar = math.sqrt(pl2)  # Pa: floor of the line pressure in g_seal (an empty line)
    q_seal = 0.0  # m³/s through the cylinder seals at the last step's chamber pressures
    for c in range(ncyl):
        q_seal += cyl_r[c, 5] * max(pcyl[c], 0.0)
    last_sel = -1
    row = 0
    for step in range(nsteps):
        t = (step0 + step) * h  # from the step count: chunked runs stay bit-identical
        pedal = inputs[step, 0]
        t_req = inputs[step, 1]
        brake = inputs[step, 2]
        grade = inputs[step, 3]
        sel = int(inputs[step, 4] + 0.5)

        # --- line: the most the pump's delivery sustains ---------------------------------
        # Quasi-static flow balance at the line node: the pump delivers
        # share·(D/2π·w − L_pump·p); it leaves through the drains, k_drain·√p (the laminar
        # part of the orifice law is left out: p ≫ p_laminar), and the cylinder seals. The
        # regulator only spills what is left, so the line cannot exceed the root p_sus of
        #     share·D/2π·w = (share·L_pump + g_seal)·p + k_drain·√p,
        # with the seals as a conductance on the line, g_seal = Σ L_c·p_c / p_line at the last
        # step: linearly implicit, so that a leaking cylinder that draws more as the line
        # rises cannot make it oscillate from step to step (the loop gain stays below 1).
        share = pump_r[3]
        q_pump = share * pump_r[1] * w[pump_i[0]]
        a_l = share * pump_r[2] + q_seal / max(pnode[line], p_laminar)
        if q_pump >= a_l * pump_r[6] + pump_r[5]:
            p_sus = math.inf  # it sustains even the regulator's maximum (the common case)
        elif q_pump <= 0.0:
            p_sus = 0.0
        else:
            # √p = 2q/(k + sqrt(k² + 4aq)): the root of a·s² + k·s = q without cancellation
            k_d = pump_r[4]
            den = k_d + math.sqrt(k_d * k_d + 4.0 * a_l * q_pump)
            p_sus = (2.0 * q_pump / den) ** 2 if den > 0.0 else math.inf

        # --- valves: command and supply give the output pressure ----------------------
        for k in range(ne):
            frac = (inputs[step, 5 + k] - eds_r[k, 1]) / (eds_r[k, 2] - eds_r[k, 1])
            frac = min(max(frac, 0.0), 1.0)
            target = eds_r[k, 3] * (frac if eds_r[k, 0] > 0.5 else 1.0 - frac)
            pcmd[k] = target + (pcmd[k] - target) * eds_r[k, 4]
        for o in range(ops_i.shape[0]):
            kind, node, sup, pil = ops_i[o, 0], ops_i[o, 1], ops_i[o, 2], ops_i[o, 3]
            if kind == 0:  # regulator: p0 + gain * p(pilot), at most p_max
                pnode[node] = min(ops_r[o, 0] + ops_r[o, 1] * pnode[pil], ops_r[o, 2])
                if node == line:
                    pnode[node] = min(pnode[node], p_sus)
            elif kind == 1:  # reducing valve, fixed set point
                pnode[node] = min(ops_r[o, 0], pnode[sup])
            elif kind == 2:  # reducing valve on a pilot: gain * p(pilot) + offset
                pnode[node] = min(max(ops_r[o, 1] * pnode[pil] + ops_r[o, 2], 0.0), pnode[sup])
            else:  # EDS: lagged set point (or where a stuck spool holds), limited by its supply
                ke = int(ops_r[o, 3])
                stuck = eds_r[ke, 5]
                p_set = pcmd[ke] if math.isnan(stuck) else stuck
                pnode[node] = min(max(p_set, 0.0), pnode[sup])

        # --- shift valves: routing weights from the MV positions -------------------------
        # MV valves: dead time after a command change, then a linear travel
        same = sel == last_sel
        for j in range(nmv):
            cmd = 1.0 if inputs[step, 5 + ne + j] > 0.5 else 0.0
            if cmd != mv_s[j, 1]:
                mv_s[j, 1] = cmd
                mv_s[j, 2] = t + (mv_r[j, 0] if cmd > 0.5 else mv_r[j, 1])
            # a stuck spool sits where it sticks; the solenoid's target and dead time run on,
            # so that freed it travels on from there
            stuck = mv_r[j, 3]
            if not math.isnan(stuck):
                mv_s[j, 0] = stuck
            mj = mv_s[j, 0]
            if mj != mpos[j]:
                same = False
            mpos[j] = mj
            moving = t + h - max(t, mv_s[j, 2])
            if moving > 0.0 and mj != mv_s[j, 1] and math.isnan(stuck):
                dm = moving / mv_r[j, 2]
                if mv_s[j, 1] > mj:
                    mv_s[j, 0] = min(mj + dm, 1.0)
                else:
                    mv_s[j, 0] = max(mj - dm, 0.0)
        if same:
            pass  # the valves have not moved: the weights stand
        elif sel != 3:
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
                    if route[4 + bits, c] >= 0:
                        W[c, route[4 + bits, c]] += wgt
        last_sel = sel

        # --- cylinders: point-implicit piston update ---------------------------------------
        q_seal = 0.0  # summed again at the new chamber pressures, for the next step's line
        for c in range(ncyl):
            area, f0, kspr, stroke, kpack = (
                cyl_r[c, 0],
                cyl_r[c, 1],
                cyl_r[c, 2],
                cyl_r[c, 3],
                cyl_r[c, 4],
            )
            leak, kfeed, cfc, kex = cyl_r[c, 5], cyl_r[c, 6], cyl_r[c, 7], cyl_r[c, 8]
            pcf = 0.0
            if cyl_i[c, 1] >= 0:
                wc = w[cyl_i[c, 1]]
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
            if cyl_i[c, 0] >= 0:
                qq, dd = _orifice(kfeed, pl2, pnode[cyl_i[c, 0]] - p)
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
            src, idx = fint[k, 3], fint[k, 4]
            if src == 0:
                x = xcyl[idx]
                st = cyl_r[idx, 3]
                fn[k] = cyl_r[idx, 4] * (x - st) if x > st else 0.0
            elif src == 1:
                fn[k] = freal[k, 2] * brake
            else:
                fn[k] = freal[k, 2] * math.cos(math.atan(grade))

        # --- drivetrain loads -------------------------------------------------------------
        F[:] = 0.0
        es = eng_i[0]
        we = w[es]
        if we < eng_r[2]:
            te = _interp(eng_tab[2], eng_tab[3], eng_i[2], we)[0] if we > 0.0 else 0.0
        else:
            full = _interp(eng_tab[0], eng_tab[1], eng_i[1], we)[0]
            drag = _interp(eng_tab[2], eng_tab[3], eng_i[2], we)[0]
            span = full - drag
            driver = drag + _interp(eng_tab[4], eng_tab[5], eng_i[3], pedal)[0] * span
            gov = min(max(eng_r[1] * (eng_r[0] - we), 0.0), span)
            te = min(max(driver, drag + gov), max(t_req, drag))
        F[es] += te
        wp, wt = w[conv_i[0]], w[conv_i[1]]
        tp, tt = 0.0, 0.0
        if wp > 0.0 or wt > 0.0:
            if wt <= wp:
                sr = max(wt, 0.0) / wp
                tp = _interp(conv_tab[0], conv_tab[1], conv_i[2], sr)[0] * wp * wp
                tt = _interp(conv_tab[2], conv_tab[3], conv_i[3], sr)[0] * tp
            else:
                sr = max(wp, 0.0) / wt
                tp = -_interp(conv_tab[0], conv_tab[1], conv_i[2], sr)[0] * wt * wt
                tt = tp
        F[conv_i[0]] -= tp
        F[conv_i[1]] += tt
        vs = veh_i[0]
        v = w[vs] * veh_r[1]
        F[vs] -= (
            0.5 * veh_r[3] * veh_r[2] * v * abs(v) + veh_r[0] * 9.80665 * math.sin(math.atan(grade))
        ) * veh_r[1]
        for s in range(sd_i.shape[0]):
            ia, ib = sd_i[s, 0], sd_i[s, 1]
            pa = phi[ia] if ia >= 0 else 0.0
            wa = w[ia] if ia >= 0 else 0.0
            tau = sd_r[s, 0] * (phi[ib] - pa - sd_r[s, 2]) + sd_r[s, 1] * (w[ib] - wa)
            if ia >= 0:
                F[ia] += tau
            F[ib] -= tau
        F[pump_i[0]] -= pump_r[0] * pnode[pump_i[1]]

        # --- friction modes and the step ------------------------------------------------------
        changed = False
        for k in range(nf):
            if fint[k, 2] == 0:  # clutch / brake
                if fn[k] <= 0.0:
                    if modes[k] != FREE:
                        modes[k] = FREE
                        changed = True
                elif modes[k] == FREE:
                    ia, ib = fint[k, 0], fint[k, 1]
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
                    ia, ib = fint[k, 0], fint[k, 1]
                    wr = w[ib] - (w[ia] if ia >= 0 else 0.0)
                    if md == FORWARD:
                        tau = freal[k, 0] * fn[k] * _mu(fmu, k, wr)
                    else:
                        tau = -freal[k, 0] * fn[k] * _mu(fmu, k, -wr)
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
                    ia, ib = fint[k, 0], fint[k, 1]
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
                cap = freal[k, 1] * _mu(fmu, k, 0.0) * freal[k, 0] * max(fn[k], 0.0)
                if fint[k, 2] == 1:
                    cap = max(cap, freal[k, 3]) if fn[k] > 0.0 else freal[k, 3]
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
            col = 0
            out[row, col] = (step0 + step + 1) * h
            col += 1
            for i in range(nnode):
                out[row, col] = pnode[i]
                col += 1
            for c in range(ncyl):
                out[row, col] = pcyl[c]
                out[row, col + 1] = xcyl[c]
                col += 2
            for i in range(n):
                out[row, col] = w[i]
                out[row, col + 1] = a[i]
                col += 2
            for j in range(nmv):
                out[row, col] = mv_s[j, 0]
                col += 1
            Bm = B_all[cfg]
            for k in range(nf):
                md = modes[k]
                ia, ib = fint[k, 0], fint[k, 1]
                wr = w[ib] - (w[ia] if ia >= 0 else 0.0)
                if md == STUCK:
                    s_ = 0.0
                    for j in range(n):
                        s_ += Bm[nc + k, j] * Ft[j]
                    tau = s_
                elif md == FORWARD:
                    tau = freal[k, 0] * max(fn[k], 0.0) * _mu(fmu, k, wr)
                elif md == BACKWARD:
                    tau = -freal[k, 0] * max(fn[k], 0.0) * _mu(fmu, k, -wr)
                else:
                    tau = 0.0
                out[row, col] = md
                out[row, col + 1] = tau
                col += 2
            for r in range(nc):
                s_ = 0.0
                for j in range(n):
                    s_ += Bm[r, j] * Ft[j]
                out[row, col] = s_
                col += 1
            row += 1
