"""The acausal reference's simulator with its right-hand side, Jacobian and event terms
compiled (``acausal_kernel.py``); the event iteration, the segments and scipy's solver are
the Python simulator's own.

``GBTEST_ACAUSAL_JIT=off`` in the environment makes a plant built afterwards run the Python
evaluation instead (the reference the compiled one is held to); a plant whose network has a
component the kernel does not know runs it too.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

from gbtest import progress
from gbtest.hydraulics.acausal import AcausalHydraulics
from gbtest.mechanics.network import ModeSystem, Network, Vector
from gbtest.mechanics.simulate import Result, Simulator, StateEvent
from gbtest.plant import acausal_kernel as K
from gbtest.plant.acausal_pack import AcausalArrays, Inputs, Unsupported, pack

ENV = "GBTEST_ACAUSAL_JIT"  # "off": the Python evaluation


def jit_wanted() -> bool:
    """Whether the environment leaves the compiled evaluation on (the default)."""
    return os.environ.get(ENV, "on").strip().lower() not in ("off", "0", "no", "false")


@contextmanager
def python_evaluation() -> Iterator[None]:
    """The acausal plants built inside run the Python evaluation (as with
    GBTEST_ACAUSAL_JIT=off): a benchmark's reference."""
    before = os.environ.get(ENV)
    os.environ[ENV] = "off"
    try:
        yield
    finally:
        if before is None:
            del os.environ[ENV]
        else:
            os.environ[ENV] = before


def acausal_simulator(
    net: Network, hyd: AcausalHydraulics, method: str, rtol: float, atol: float
) -> Simulator:
    """The simulator of an acausal plant: compiled unless switched off or unsupported."""
    if jit_wanted():
        try:
            pk = pack(hyd.circuit, net, hyd)
        except Unsupported:
            pk = None
        if pk is not None:
            return CompiledSimulator(net, hyd, pk, method, rtol, atol)
    return Simulator(net, method=method, rtol=rtol, atol=atol, coupling=hyd, track_work=False)


class CompiledSimulator(Simulator):
    """The Simulator of an acausal plant (no work states), its evaluation compiled."""

    def __init__(
        self,
        net: Network,
        hyd: AcausalHydraulics,
        pk: AcausalArrays,
        method: str,
        rtol: float,
        atol: float,
    ) -> None:
        super().__init__(net, method=method, rtol=rtol, atol=atol, coupling=hyd, track_work=False)
        self.hyd = hyd
        self.pk = pk
        self.inputs = Inputs(hyd.act, pk.signals)
        self._sys: ModeSystem = net.system(())
        self._st = np.zeros(0, dtype=np.int64)
        # the event terms at the last state the events asked for (they ask together)
        self._ev_t = math.nan
        self._ev_y: Vector | None = None
        self._ev: tuple[Vector, Vector] = (np.zeros(0), np.zeros(0))
        none = np.zeros(0)
        self._ev_buf: tuple[Vector, Vector, Vector, Vector, Vector] = (none, none, none, none, none)
        self._segment()

    def repack(self) -> None:
        """A fault changed a component: read them all again."""
        self.pk.repack()
        self.inputs.forget()
        self._ev_y = None

    def run(self, t_end: float, t_eval: Vector | None = None, dt_out: float = 1e-3) -> Result:
        self.inputs.forget()  # a closed loop has set its inputs since
        return super().run(t_end, t_eval=t_eval, dt_out=dt_out)

    def _time_events(self, t0: float, t1: float) -> list[float]:
        breaks = super()._time_events(t0, t1)
        self.inputs.intervals(breaks)  # what holds between two of them is read once
        return breaks

    # -- the mode configuration of a segment ---------------------------------------------
    def _segment(self) -> None:
        self._sys = sys = self.net.system(self.net.stuck_of(self.modes))
        self._st = _mode_state(self.modes, self.free, self.hyd.free)
        pk = self.pk
        self._args = (sys.A, sys.B, self._st, pk.R, pk.Z, pk.MU, pk.TAB)  # what a call reads
        self._ev_y = None
        nf = len(self.net.friction)
        self._ev_buf = (np.zeros(self.n), np.zeros(self._sys.B.shape[0]), np.zeros(nf),
                        np.zeros(nf), np.zeros(2))  # fmt: skip

    def _state_events(self) -> list[StateEvent]:
        self._segment()  # a segment starts: its configuration holds until it ends
        return super()._state_events()

    # -- the compiled evaluation -----------------------------------------------------------
    def _rhs(self, t: float, y: Vector) -> Vector:
        self.stats["rhs"] += 1
        progress.tick(t)
        out = np.empty_like(y)
        K.rhs(t, y, self.inputs.at(t), *self._args, out)
        return out

    def _jac(self, t: float, y: Vector) -> Vector:
        J = np.zeros((len(y), len(y)))
        K.jacobian(t, y, self.inputs.at(t), *self._args, J)
        return J

    def _terms(
        self, t: float, y: Vector, full: bool = True
    ) -> tuple[Vector, Vector, Vector, Vector, Vector]:
        """Accelerations, multipliers, element torques, holding capacities and the powers
        (meshes, into the oil) at this state, in the loaded configuration (not full: the
        multipliers, and the torques and capacities of the stuck elements; in buffers of the
        segment, valid until the next call)."""
        if full:
            nf = len(self.net.friction)
            out = (np.empty(self.n), np.empty(self._sys.B.shape[0]), np.empty(nf),
                   np.empty(nf), np.empty(2))  # fmt: skip
        else:
            out = self._ev_buf
        K.evaluate(y, self.inputs.at(t), *self._args, *out, full)
        return out

    def _evaluate(
        self, t: float, y: Vector
    ) -> tuple[Vector, Vector, list[float], list[float], float, float]:
        # The event iteration reads the elements' capacities and normal forces in Python
        # (FrictionElement.tau0_max): the hydraulics set them for this state, as they do for
        # the Python evaluation. The powers of loads and elements it does not read.
        self.hyd.prepare(t, y[: self.n], y[self.ih :])
        self._segment()
        a, lam, _, _, power = self._terms(t, y)
        return a, lam, [], [], float(power[0]), float(power[1])

    def element_torques(self, t: float, y: Vector) -> tuple[Vector, Vector, Vector]:
        self._segment()
        a, lam, tau, _, _ = self._terms(t, y)
        return a, tau, lam[: len(self.net.constraints)]

    def _breakaway_margin(
        self, t: float, y: Vector, members: list[tuple[int, int]], one_way: bool
    ) -> float:
        if y is not self._ev_y or t != self._ev_t:
            _, lam, _, cap, _ = self._terms(t, y, full=False)
            self._ev_t, self._ev_y, self._ev = t, y, (lam, cap)
        lam, cap = self._ev
        tau = sum(float(lam[row]) for _, row in members)
        c = sum(float(cap[k]) for k, _ in members)
        return c - tau if one_way else c - abs(tau)

    def _sample(
        self,
        dense: Any,
        t_eval: Vector,
        out_i: int,
        t_stop: float,
        rows: list[tuple[float, Vector, list[int], list[bool]]],
    ) -> int:
        # the segment's instants at once: one interpolation, not one call per instant
        end = int(np.searchsorted(t_eval, t_stop, side="left"))
        if end > out_i:
            Y = np.asarray(dense(t_eval[out_i:end]), dtype=float).T
            md, fr = list(self.modes), list(self.free)
            rows.extend((float(ts), y, md, fr) for ts, y in zip(t_eval[out_i:end], Y, strict=True))
        return max(end, out_i)

    def _result(self, rows: list[tuple[float, Vector, list[int], list[bool]]]) -> Result:
        n, nf, nc = self.n, self.nf, len(self.net.constraints)
        N = len(rows)
        t = np.array([r[0] for r in rows], dtype=float)
        Y = np.array([r[1] for r in rows], dtype=float).reshape(N, len(self.y))
        U = self.inputs.rows(t)
        A, tau, lam = np.empty((N, n)), np.empty((N, nf)), np.empty((N, nc))
        pk = self.pk
        i = 0
        while i < N:  # the rows of one configuration at once
            md, fr = rows[i][2], rows[i][3]
            j = i + 1
            while j < N and rows[j][2] == md and rows[j][3] == fr:
                j += 1
            sys = self.net.system(self.net.stuck_of(md))
            st = _mode_state(md, fr, self.hyd.free)
            K.evaluate_rows(
                Y[i:j], U[i:j], sys.A, sys.B, st, pk.R, pk.Z, pk.MU, pk.TAB,
                A[i:j], lam[i:j], tau[i:j],
            )  # fmt: skip
            i = j
        modes = np.array([r[2] for r in rows], dtype=int).reshape(N, nf)
        return Result(
            network=self.net, t=t, w=Y[:, :n], phi=Y[:, n : 2 * n], a=A, modes=modes,
            tau=tau, constraint_torques=lam, work_loads=Y[:, 2 * n : 2 * n],
            work_friction=Y[:, 2 * n : 2 * n], work_mesh=np.zeros(N), extra=Y[:, self.ih :],
            events=list(self.events), stats=dict(self.stats),
        )  # fmt: skip

    def warm_up(self) -> None:
        """Compile every kernel now (or load it from numba's cache), at the present state."""
        t, y = self.t, self.y.copy()
        self._segment()
        self._rhs(t, y)
        self.stats["rhs"] -= 1
        self._jac(t, y)
        self._terms(t, y)
        self._result([(t, y, list(self.modes), list(self.free))])


def _mode_state(modes: list[int], free: list[bool], held: list[bool]) -> np.ndarray:
    """The modes, the simulator's free flags and the cylinders', as the kernels read them."""
    return np.array([*modes, *map(int, free), *map(int, held)], dtype=np.int64)
