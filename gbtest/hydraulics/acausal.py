"""Acausal formulation: a lumped oil volume at every node, flows from the pressure differences.

States: the pressure of every node (``line``, ``pilot``, the EDS outputs, the channels, every
cylinder chamber), every piston position and every EDS set-point lag. Each node obeys

    dp/dt = E(p)/V · (Σ q_in − Σ q_out − dV/dt)

where the flows come from the components on the node (pump, orifices, regulator, reducing
valves, EDS, shift valves, cylinders). The pistons are massless with seal damping (the
piston/oil-column mode is removed, docs/performance.md §5.1): c·dx/dt = A·(p + p_cf) − F0 − k·x −
F_pack(x). The spool valves are quasi-static (opening proportional to their pressure error).
Every flow is written once, with its derivatives, for the analytic dense Jacobian.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import scipy

from gbtest.errors import SimulationError
from gbtest.hydraulics.actuation import Actuation
from gbtest.hydraulics.circuit import (
    EDGE_SMOOTHING,
    TANK,
    Circuit,
    Cylinder,
    pump_flow,
    pump_torque,
    spool_edge,
)
from gbtest.hydraulics.thermal import set_oil_temperature
from gbtest.mechanics.network import Network, Vector
from gbtest.mechanics.simulate import Simulator, StateEvent
from gbtest.signals import Signal

DT_JAC = 1e-3  # K: the temperature step of the Jacobian's difference


def edge(u: float) -> tuple[float, float]:
    """Opening 0..1 of a spool edge at overlap u (1 = fully open), and its slope."""
    return spool_edge(u, EDGE_SMOOTHING)


@dataclass
class NormalForce(Signal):
    """f_normalized of a friction element, set from its cylinder's pack force."""

    fn_max: float
    current: float = 0.0

    def value(self, t: float) -> float:
        return self.current


class _CylinderEvent:
    """The piston reaching the pack (the element engages) or leaving it (it becomes free)."""

    terminal = True

    def __init__(self, hyd: AcausalHydraulics, c: int, ih: int) -> None:
        self.hyd, self.c, self.row = hyd, c, ih + hyd.ix0 + c
        self.direction = 1.0 if hyd.free[c] else -1.0
        self.stroke = hyd.cyl[c].stroke
        self.element = hyd.elements[c]

    def __call__(self, t: float, y: Vector) -> float:
        return float(y[self.row]) - self.stroke

    def trigger(self) -> None:
        # Only the free flag changes; the event iteration then re-reads every element. (A
        # slip crossing would also force the element to stick, which is not what happened.)
        self.hyd.free[self.c] = not self.hyd.free[self.c]


class AcausalHydraulics:
    """The circuit as a coupled subsystem of the drivetrain simulator (see ``Coupling``)."""

    def __init__(
        self,
        circuit: Circuit,
        net: Network,
        forces: Mapping[str, NormalForce],
        act: Actuation,
        oil_temp_c: float = 80.0,
    ) -> None:
        self.circuit, self.net, self.act = circuit, net, act
        self.oil_temp_c = oil_temp_c  # °C at the start
        self.oil = circuit.oil
        self.nodes = list(circuit.nodes)
        self.node_ix = {name: i for i, name in enumerate(self.nodes)}
        self.nn = len(self.nodes)
        self.cyl: list[Cylinder] = list(circuit.cylinders)
        self.nc = len(self.cyl)
        self.ne = len(circuit.eds)
        self.ix0 = self.nn  # piston positions
        self.ie0 = self.nn + self.nc  # EDS set-point lags
        self.iq0 = self.ie0 + self.ne  # cumulative pump and sump volumes (mass balance)
        self.it = self.iq0 + 2  # the oil's temperature, °C
        self.n_states = self.it + 1
        self.thermal = circuit.thermal
        self._temp_applied = math.nan  # the temperature the parameters were last set for
        self.forces = [forces[c.element] for c in self.cyl]
        self.elements = [net.element_index(c.element) for c in self.cyl]
        self.element_cyl = {k: c for c, k in enumerate(self.elements)}
        self.free = [True] * self.nc
        self.V = [circuit.volumes.get(name, 0.0) for name in self.nodes]
        self.cyl_node = [self.node_ix[c.node] for c in self.cyl]
        self.pump_shaft = [net.index[p.shaft] for p in circuit.pumps]
        self.cf_shaft = [
            net.index[c.centrifugal.shaft] if c.centrifugal and c.centrifugal.enabled else -1
            for c in self.cyl
        ]
        self.ex_area = math.pi * circuit.routing.exhaust_diameter**2 / 4.0
        self._p_line = 0.0

    # -- initial state --------------------------------------------------------------------
    def y0(self) -> Vector:
        h = np.zeros(self.n_states)
        for c, cyl in enumerate(self.cyl):
            # At rest against the back stop: A·0 - F0 = k_stop·x.
            h[self.ix0 + c] = -cyl.spring_preload / (cyl.spring_rate + cyl.pack_stiffness)
        h[self.it] = self.oil_temp_c
        return h

    def _oil_at(self, temp_c: float) -> None:
        """The temperature-dependent parameters at this oil temperature."""
        if temp_c != self._temp_applied:
            set_oil_temperature(self.circuit, self.net, temp_c)
            self._temp_applied = temp_c

    def settled(self, w: Vector, seconds: float, rtol: float = 1e-6) -> Vector:
        """The state after ``seconds`` under the inputs at t = 0, from y0, with the drivetrain
        held at the speeds w (a rolling start: the pump turns, the cylinders fill); the
        cumulative volumes start again from 0."""

        nq = self.iq0  # the cumulative volumes and the temperature stand still

        def rhs(t: float, h: Vector) -> Vector:
            out = np.zeros(self.n_states)
            self._eval(0.0, w, h, out, None, None, 0.0)
            out[nq:] = 0.0
            return out

        def jac(t: float, h: Vector) -> Vector:
            Jh = np.zeros((self.n_states, self.n_states))
            self._eval(
                0.0, w, h, np.zeros(self.n_states), Jh, np.zeros((self.n_states, len(w))), 0.0
            )
            Jh[nq:] = 0.0
            return Jh

        sol = scipy.integrate.solve_ivp(
            rhs, (0.0, seconds), self.y0(), method="BDF", jac=jac, rtol=rtol, atol=self.atol()
        )
        if sol.status < 0:
            raise SimulationError(f"{self.circuit.file}: the start did not settle: {sol.message}")
        h = np.asarray(sol.y[:, -1], dtype=float).copy()
        h[nq : self.it] = 0.0
        for c, cyl in enumerate(self.cyl):
            self.free[c] = not float(h[self.ix0 + c]) > cyl.stroke
        return h

    def atol(self) -> Vector:
        """1 Pa on pressures, 10 nm on pistons, 1e-12 m³ on the cumulative volumes."""
        tol = np.empty(self.n_states)
        tol[: self.nn] = 1.0
        tol[self.ix0 : self.ie0] = 1e-8
        tol[self.ie0 : self.iq0] = 1.0
        tol[self.iq0 : self.it] = 1e-12
        tol[self.it] = 1e-4  # K
        return tol

    def ix(self, node: str) -> int:
        return -1 if node == TANK else self.node_ix[node]

    # -- coupling to the drivetrain --------------------------------------------------------
    def prepare(self, t: float, w: Vector, h: Vector) -> None:
        self._oil_at(float(h[self.it]))
        for c, cyl in enumerate(self.cyl):
            f = self.forces[c]
            fpack = cyl.pack_force(float(h[self.ix0 + c]))[0]
            f.current = max(fpack, 0.0) / f.fn_max

    def add_torques(self, t: float, w: Vector, h: Vector, F: Vector) -> None:
        # The drive torque is D/2π·p/η whatever share of its flow the pump delivers (fault
        # pump_delivery), as in the causal model.
        for p, s in zip(self.circuit.pumps, self.pump_shaft, strict=True):
            F[s] -= pump_torque(p.torque_per_pa, float(h[self.node_ix[p.out]]))

    def is_free(self, element: int) -> bool | None:
        c = self.element_cyl.get(element)
        return None if c is None else self.free[c]

    def state_events(self, sim: Simulator) -> list[StateEvent]:
        return [_CylinderEvent(self, c, sim.ih) for c in range(self.nc)]

    def time_events(self, t0: float, t1: float) -> list[float]:
        return self.act.events(t0, t1)

    # -- equations --------------------------------------------------------------------------
    def rhs(self, t: float, w: Vector, h: Vector, out: Vector, heat_w: float) -> None:
        self._eval(t, w, h, out, None, None, heat_w)

    def jacobian(
        self, t: float, w: Vector, h: Vector, modes: Sequence[int], J: Vector, A: Vector
    ) -> None:
        n = self.net.n
        ih = J.shape[0] - self.n_states
        Jh = np.zeros((self.n_states, self.n_states))
        Jw = np.zeros((self.n_states, n))
        base = np.zeros(self.n_states)
        self._eval(t, w, h, base, Jh, Jw, 0.0)
        if self.thermal is not None:
            # how the flows follow the temperature (viscosity), by a difference: the
            # leakages and passages' equations take it as a parameter, not as a state
            hot = h.copy()
            hot[self.it] += DT_JAC
            up = np.zeros(self.n_states)
            self._eval(t, w, hot, up, None, None, 0.0)
            Jh[: self.it, self.it] = (up[: self.it] - base[: self.it]) / DT_JAC
            # and the drivetrain's torques (the packs' mu and their films' drag)
            net, zero = self.net, np.zeros(n)
            free = [
                held if (held := self.is_free(k)) is not None else e.fn(t) <= 0.0
                for k, e in enumerate(net.friction)
            ]
            F_hot = net.forces(t, w, zero, modes, free)[0]
            self._oil_at(float(h[self.it]))
            F_base = net.forces(t, w, zero, modes, free)[0]
            dF_dT = (F_hot - F_base) / DT_JAC
        J[ih:, ih:] = Jh
        J[ih:, :n] = Jw
        # The network's torques by the hydraulic states: pump drive by line pressure, the
        # sliding torque of every engaged element by its piston position.
        dF = np.zeros((n, self.n_states))
        for p, s in zip(self.circuit.pumps, self.pump_shaft, strict=True):
            dF[s, self.node_ix[p.out]] -= p.torque_per_pa
        wl = w.tolist()
        for c, cyl in enumerate(self.cyl):
            k = self.elements[c]
            e = self.net.friction[k]
            md = modes[k]
            x = float(h[self.ix0 + c])
            if self.free[c] or x <= cyl.stroke or md not in (1, -1):
                continue
            fn = e.fn(t)
            if fn <= 0.0:
                continue
            # tau is proportional to the normal force: d tau/dx = tau/F_N · k_pack.
            tau = e.sliding_torque(t, e.w_rel(wl), md)
            dtau = tau / fn * cyl.pack_stiffness
            if e.a >= 0:
                dF[e.a, self.ix0 + c] += dtau
            dF[e.b, self.ix0 + c] -= dtau
        if self.thermal is not None:
            dF[:, self.it] = dF_dT
        J[:n, ih:] = A @ dF

    def _eval(
        self,
        t: float,
        w: Vector,
        h: Vector,
        out: Vector,
        Jh: Vector | None,
        Jw: Vector | None,
        heat_w: float,
    ) -> None:
        oil = self.oil
        self._oil_at(float(h[self.it]))
        nn = self.nn
        p = h[:nn].tolist()
        Q = [0.0] * nn
        jac = Jh is not None and Jw is not None
        to_tank = 0.0
        pump_geo = 0.0
        # dQ[node] accumulates the derivatives of the node's net inflow by the states.
        dQ = np.zeros((nn, self.n_states)) if jac else None
        dQw = np.zeros((nn, self.net.n)) if jac else None
        dtank = np.zeros(self.n_states) if jac else None

        def flow(a: int, b: int, q: float, dqa: float, dqb: float) -> None:
            """q from node a to node b (-1: sump); dqa, dqb: dq/dp_a, dq/dp_b."""
            nonlocal to_tank
            if a >= 0:
                Q[a] -= q
            else:
                to_tank -= q  # drawn from the sump
                if dtank is not None and b >= 0:
                    dtank[b] -= dqb
            if b >= 0:
                Q[b] += q
            else:
                to_tank += q
                if dtank is not None and a >= 0:
                    dtank[a] += dqa
            if dQ is not None:
                for node, sgn in ((a, -1.0), (b, 1.0)):
                    if node < 0:
                        continue
                    if a >= 0:
                        dQ[node, a] += sgn * dqa
                    if b >= 0:
                        dQ[node, b] += sgn * dqb

        def pr(i: int) -> float:
            return 0.0 if i < 0 else p[i]

        # Pump: geometric flow minus leakage into its outlet, both scaled by the delivered
        # share (a worn or aerated pump fills its chambers with that share of oil).
        for pump, s in zip(self.circuit.pumps, self.pump_shaft, strict=True):
            o = self.node_ix[pump.out]
            share = pump.delivery  # a plant fault's, like the EDS's and cylinders' below
            geo = pump_flow(share, pump.flow_per_rad, float(w[s]))
            leak = share * (pump.gap_leakage * p[o])
            pump_geo += geo
            heat_w += pump_torque(pump.torque_per_pa, p[o]) * float(w[s])  # all of it, as heat
            Q[o] += geo - leak
            to_tank += leak
            if dQ is not None and dQw is not None and dtank is not None and Jw is not None:
                dQ[o, o] -= share * pump.gap_leakage
                dQw[o, s] += share * pump.flow_per_rad
                dtank[o] += share * pump.gap_leakage
                Jw[self.iq0, s] += share * pump.flow_per_rad

        for orf in self.circuit.orifices:
            a, b = self.ix(orf.a), self.ix(orf.b)
            q, dq = oil.orifice(math.pi * orf.diameter**2 / 4.0, pr(a) - pr(b))
            flow(a, b, q, dq, -dq)

        # Main regulator: spill edge opens with the excess over its set point.
        for reg in self.circuit.regulators:
            o, pil = self.node_ix[reg.node], self.node_ix[reg.pilot]
            pset = reg.setpoint(p[pil])
            sat = pset >= reg.p_max
            u = 0.5 + (p[o] - pset) / reg.band  # half open at the set point
            s_open, ds = edge(u)
            area = reg.area_max * s_open
            q, dq = oil.orifice(area, p[o])
            flow(o, -1, q, dq, 0.0)
            if dQ is not None and dtank is not None:
                dqdu = q / area * reg.area_max * ds
                dQ[o, o] -= dqdu / reg.band
                dtank[o] += dqdu / reg.band
                if not sat:
                    dQ[o, pil] += dqdu * reg.gain / reg.band
                    dtank[pil] -= dqdu * reg.gain / reg.band

        # Reducing valves and EDS: supply edge opens below the set point, exhaust edge above.
        for v in self.circuit.valves:
            pil = self.node_ix[v.pilot] if v.pilot else -1
            pset = v.setpoint(p[pil] if pil >= 0 else 0.0)
            dset = v.gain if pil >= 0 else 0.0
            self._three_way(
                self.node_ix[v.supply],
                self.node_ix[v.out],
                pset,
                pil,
                dset,
                v.band,
                v.area_max,
                flow,
                dQ,
                dtank,
                p,
            )
        for k, eds in enumerate(self.circuit.eds):
            j = self.ie0 + k
            pcmd = float(h[j])
            stuck = eds.stuck
            # A stuck spool holds its stuck set point; the lag behind it runs on regardless.
            free = math.isnan(stuck)
            self._three_way(
                self.node_ix[eds.supply],
                self.node_ix[eds.out],
                pcmd if free else stuck,
                -2 - j if free else -1,
                1.0 if free else 0.0,
                eds.band,
                eds.area_max,
                flow,
                dQ,
                dtank,
                p,
            )
            target = eds.setpoint(self.act.current(k, t))
            tau = eds.lag
            out[j] = (target - pcmd) / tau
            if Jh is not None:
                Jh[j, j] = -1.0 / tau

        # Shift valves, cylinder feeds and exhausts, seal leakage, pistons.
        weights = self.act.routing(t)
        dVdt = [0.0] * nn
        for c, cyl in enumerate(self.cyl):
            node = self.cyl_node[c]
            feed_area = math.pi * cyl.feed_diameter**2 / 4.0
            routed = 0.0
            if cyl.feed is not None:
                src = self.node_ix[cyl.feed]
                q, dq = oil.passage(feed_area, cyl.r_passage, p[src] - p[node])
                flow(src, node, q, dq, -dq)
            else:
                for ch, wgt in weights.get(cyl.name, {}).items():
                    src = self.node_ix[ch]
                    q, dq = oil.passage(feed_area, cyl.r_passage, p[src] - p[node])
                    flow(src, node, wgt * q, wgt * dq, -wgt * dq)
                    routed += wgt
                ex = 1.0 - routed
                if ex > 1e-12:
                    q, dq = oil.orifice(self.ex_area, p[node])
                    flow(node, -1, ex * q, ex * dq, 0.0)
            leakage = cyl.seal_leakage
            flow(node, -1, leakage * p[node], leakage, 0.0)
            ixc = self.ix0 + c
            x = float(h[ixc])
            pcf, dpcf = (0.0, 0.0)
            if self.cf_shaft[c] >= 0 and cyl.centrifugal is not None:
                pcf, dpcf = cyl.centrifugal.pressure(oil.density, float(w[self.cf_shaft[c]]))
            load, dload = cyl.piston_load(x)
            xdot = (cyl.area * (p[node] + pcf) - load) / cyl.seal_damping
            out[ixc] = xdot
            dVdt[node] = cyl.area * xdot
            if Jh is not None and Jw is not None:
                Jh[ixc, ixc] = -dload / cyl.seal_damping
                Jh[ixc, node] = cyl.area / cyl.seal_damping
                if self.cf_shaft[c] >= 0:
                    Jw[ixc, self.cf_shaft[c]] = cyl.area * dpcf / cyl.seal_damping

        # Node pressures.
        for i in range(nn):
            vol = self.V[i]
            c = -1
            if vol == 0.0:
                c = self.cyl_node.index(i)
                cyl = self.cyl[c]
                vol = cyl.dead_volume + cyl.area * float(h[self.ix0 + c])
            E, dE = oil.E(p[i])
            net_in = Q[i] - dVdt[i]
            out[i] = E / vol * net_in
            if Jh is not None and Jw is not None and dQ is not None and dQw is not None:
                row = E / vol * dQ[i]
                row[i] += dE / vol * net_in
                if c >= 0:
                    cyl = self.cyl[c]
                    ixc = self.ix0 + c
                    # dV/dt = A·xdot: its derivatives come from the piston row.
                    row -= E / vol * cyl.area * Jh[ixc]
                    row[ixc] -= E * net_in * cyl.area / (vol * vol)
                    Jw[i] = E / vol * (dQw[i] - cyl.area * Jw[ixc])
                else:
                    Jw[i] = E / vol * dQw[i]
                Jh[i] = row
        out[self.iq0] = pump_geo
        out[self.iq0 + 1] = to_tank
        th = self.thermal
        out[self.it] = 0.0 if th is None else th.rate(heat_w, float(h[self.it]))
        if Jh is not None and th is not None:
            Jh[self.it, self.it] = -th.cooler_conductance / th.heat_capacity
        if Jh is not None and dtank is not None:
            Jh[self.iq0 + 1] = dtank

    def _three_way(
        self,
        sup: int,
        o: int,
        pset: float,
        pilot: int,
        dset: float,
        band: float,
        area_max: float,
        flow: Callable[[int, int, float, float, float], None],  # (a, b, q, dq/dpa, dq/dpb)
        dQ: Vector | None,
        dtank: Vector | None,
        p: list[float],
    ) -> None:
        """Supply and exhaust edges of a spool that holds node o at pset.

        pilot >= 0: pset depends on that node's pressure with slope dset; pilot <= -2: on the
        state -2 - pilot (an EDS lag), recorded in dQ the same way.
        """
        oil = self.oil
        u = (pset - p[o]) / band
        s_sup, ds_sup = edge(u)
        s_ex, ds_ex = edge(-u)
        a_sup, a_ex = area_max * s_sup, area_max * s_ex
        q_s, dq_s = oil.orifice(a_sup, p[sup] - p[o])
        q_e, dq_e = oil.orifice(a_ex, p[o])
        flow(sup, o, q_s, dq_s, -dq_s)
        flow(o, -1, q_e, dq_e, 0.0)
        if dQ is None or dtank is None:
            return
        # Opening by the pressure error: du/dp_o = -1/band, du/dp_set = 1/band.
        dqs_du = q_s / a_sup * area_max * ds_sup
        dqe_du = -q_e / a_ex * area_max * ds_ex
        d_out_du = dqs_du - dqe_du  # net inflow to o per unit u
        dQ[o, o] -= d_out_du / band
        dQ[sup, o] += dqs_du / band
        dtank[o] -= dqe_du / band
        col = pilot if pilot >= 0 else (-2 - pilot if pilot <= -2 else -1)
        if col >= 0:
            dQ[o, col] += d_out_du * dset / band
            dQ[sup, col] -= dqs_du * dset / band
            dtank[col] += dqe_du * dset / band
