"""A rotational network: shafts with inertia, kinematic constraints, loads and friction elements.

Equations (one linear solve per mode configuration, MSL "coupled friction elements"):

    J · dw/dt = F(t, w, phi) - G_c^T · lambda        (every shaft, J may be 0)
    G_c · dw/dt = 0                                 (gears, planetary sets, stuck elements)

``G_c`` holds one row per ideal gear or planetary set and one per stuck friction element; the
multiplier of a stuck element's row is its friction torque ``tau`` in the MSL sign. For a given
set of stuck elements the saddle-point matrix is constant, so its inverse is computed once and
cached: the accelerations and constraint torques are then two matrix-vector products.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from gbtest.errors import SimulationError
from gbtest.mechanics.friction import FREE, HOUSING, STUCK, FrictionElement
from gbtest.mechanics.mesh import mesh_loss

Vector = NDArray[np.float64]


@dataclass
class Shaft:
    """A rigid rotating member: inertia J (kg·m²), initial speed w0 (rad/s) and angle phi0 (rad)."""

    name: str
    J: float
    w0: float = 0.0
    phi0: float = 0.0


class Load(Protocol):
    """A component that applies torques computed from time and the shaft states."""

    name: str

    def add_torques(self, t: float, w: Vector, phi: Vector, F: Vector) -> float:
        """Add torques (N·m) to F by shaft index; return the power delivered to the shafts, W."""
        ...

    def add_jacobian(self, t: float, w: Vector, phi: Vector, dFdw: Vector, dFdphi: Vector) -> None:
        """Add the derivatives of its torques by shaft speeds and angles (n x n each)."""
        ...


@dataclass
class Constraint:
    """A linear kinematic constraint ``sum(coef_i * w_i) = 0`` (ideal gear, planetary set),
    with the losses of its meshes (``gbtest.mechanics.mesh``): 1 − efficiency, in the frame
    of its carrier (the housing for a fixed-axis gear)."""

    name: str
    coefs: dict[int, float]
    carrier: int = HOUSING
    loss: float = 0.0


@dataclass
class ModeSystem:
    """The inverse saddle-point matrix of one mode configuration, split into its blocks."""

    A: Vector  # n x n: generalized torque -> acceleration
    B: Vector  # m x n: generalized torque -> constraint torques (rows: fixed, then stuck)
    P: Vector  # n x m: constraint violation -> M-weighted speed correction
    G: Vector  # m x n: the constraint rows
    dof: int


@dataclass
class Network:
    """Shafts, constraints, loads and friction elements, with shaft lookup by name."""

    file: str
    shafts: list[Shaft]
    index: dict[str, int]
    constraints: list[Constraint]
    loads: list[Load]
    friction: list[FrictionElement]
    # signals, inputs, gearbox and the [network] table's own keys: each its own type, by key
    meta: dict[str, Any] = field(default_factory=dict)
    # what warms the gearbox oil (a circuit's [thermal] heated_by; see heat_into_oil)
    heated: frozenset[str] = frozenset()
    _systems: dict[tuple[int, ...], ModeSystem] = field(default_factory=dict, repr=False)
    _fixed: Vector | None = field(default=None, repr=False)

    @property
    def n(self) -> int:
        return len(self.shafts)

    def J(self) -> Vector:
        return np.array([s.J for s in self.shafts], dtype=float)

    def element(self, name: str) -> FrictionElement:
        for e in self.friction:
            if e.name == name or e.freewheel == name:
                return e
        raise KeyError(name)

    def element_index(self, name: str) -> int:
        # by name, as element() finds it (list.index would compare whole dataclasses)
        for k, e in enumerate(self.friction):
            if e.name == name or e.freewheel == name:
                return k
        raise KeyError(name)

    @property
    def lossy(self) -> bool:
        return any(c.loss > 0.0 for c in self.constraints)

    def fixed_rows(self) -> Vector:
        """The rows of the gears and planetary sets (nc x n)."""
        if self._fixed is None:
            self._fixed = self.rows(())
        return self._fixed

    def add_mesh_losses(self, w: Vector, lam: Vector, F: Vector) -> tuple[float, float]:
        """Add the mesh losses of every gear and set, at the multipliers lam of their rows
        (the lossless solve's), to the torques F; return the power they dissipate and the
        part of it dissipated in the gearbox oil (the sets ``heated`` names), W."""
        rows = self.fixed_rows()
        p = p_oil = 0.0
        for j, c in enumerate(self.constraints):
            pj = mesh_loss(rows[j], self.n, float(lam[j]), c.carrier, c.loss, w, F)
            p += pj
            if c.name in self.heated:
                p_oil += pj
        return p, p_oil

    def heat_into_oil(self, p_loads: Sequence[float], p_fric: Sequence[float]) -> float:
        """The power (W) the loads and friction elements ``heated`` names dissipate, from
        the powers they deliver to the shafts (``forces``: a dissipation is negative)."""
        if not self.heated:
            return 0.0
        q = 0.0
        for ld, p in zip(self.loads, p_loads, strict=True):
            if ld.name in self.heated:
                q -= p
        for e, p in zip(self.friction, p_fric, strict=True):
            if e.name in self.heated:
                q -= p
        return q

    def mesh_loss_map(self, w: Vector, B: Vector, F: Vector) -> Vector:
        """d(loss torques)/d(torques) at F (n x n), the members that take each set's loss
        held: the loss of member m is loss·fade·c_m·lambda_j with lambda_j = B_j·F."""
        M = np.zeros((self.n, self.n))
        rows = self.fixed_rows()
        lam = B @ F
        for j, c in enumerate(self.constraints):
            if c.loss == 0.0:
                continue
            dF = np.zeros(self.n)
            mesh_loss(rows[j], self.n, 1.0, c.carrier, c.loss, w, dF)  # per unit lambda
            if lam[j] < 0.0:  # the other members take it: evaluate at the sign it has
                dF = np.zeros(self.n)
                mesh_loss(rows[j], self.n, -1.0, c.carrier, c.loss, w, dF)
                dF = -dF
            M += np.outer(dF, B[j])
        return M

    def constraint_row(self, coefs: dict[int, float]) -> Vector:
        row = np.zeros(self.n)
        for i, c in coefs.items():
            if i != HOUSING:
                row[i] += c
        return row

    def friction_row(self, e: FrictionElement) -> Vector:
        return self.constraint_row({e.b: 1.0, e.a: -1.0})

    def rows(self, stuck: Sequence[int]) -> Vector:
        rows = [self.constraint_row(c.coefs) for c in self.constraints]
        rows += [self.friction_row(self.friction[k]) for k in stuck]
        return np.array(rows, dtype=float).reshape(len(rows), self.n)

    def system(self, stuck: tuple[int, ...]) -> ModeSystem:
        """The cached solution operators for the configuration with these stuck elements."""
        sys = self._systems.get(stuck)
        if sys is None:
            sys = self._build_system(stuck)
            self._systems[stuck] = sys
        return sys

    def saddle(self, G: Vector) -> Vector:
        """The saddle-point matrix [[J, G^T], [G, 0]] of the constraint rows G: it maps
        (accelerations, multipliers) to (torques, 0)."""
        n, m = self.n, G.shape[0]
        K = np.zeros((n + m, n + m))
        K[:n, :n] = np.diag(self.J())
        K[:n, n:] = G.T  # J·a = F - G^T·lambda: a stuck element applies +tau on a, -tau on b
        K[n:, :n] = G
        return K

    def _build_system(self, stuck: tuple[int, ...]) -> ModeSystem:
        n = self.n
        G = self.rows(stuck)
        m = G.shape[0]
        K = self.saddle(G)
        rank_g = int(np.linalg.matrix_rank(G)) if m else 0
        # Redundant constraints (a stuck element closing a loop) leave the split of their
        # torques indeterminate, as in MSL; the pseudo-inverse picks the least-norm split.
        # One decomposition gives it and K's rank (numpy's pinv and matrix_rank, each of
        # which would decompose K again: a network has 2^elements configurations).
        u, sv, vt = np.linalg.svd(K, full_matrices=False)
        keep = sv > 1e-13 * sv.max()
        inv = np.divide(1.0, sv, where=keep, out=np.zeros_like(sv))
        Kinv = np.asarray(vt.T @ (inv[:, None] * u.T), dtype=np.float64)
        rank_k = int(np.count_nonzero(sv > sv.max() * max(K.shape) * np.finfo(float).eps))
        # A massless shaft that no constraint determines makes the model ill-posed.
        if rank_k < n + rank_g:
            names = [self.shafts[i].name for i in range(n) if self.shafts[i].J == 0.0]
            raise SimulationError(
                f"{self.file}: the mode configuration with stuck "
                f"{[self.friction[k].name for k in stuck]} leaves a massless shaft "
                f"undetermined (massless shafts: {', '.join(names) or 'none'})"
            )
        return ModeSystem(
            A=Kinv[:n, :n].copy(),
            B=Kinv[n:, :n].copy(),
            P=Kinv[:n, n:].copy(),
            G=G,
            dof=n - rank_g,
        )

    def stuck_of(self, modes: Sequence[int]) -> tuple[int, ...]:
        return tuple(k for k, md in enumerate(modes) if md == STUCK)

    def forces(
        self, t: float, w: Vector, phi: Vector, modes: Sequence[int], free: Sequence[bool]
    ) -> tuple[Vector, list[float], list[float]]:
        """Torques on every shaft, and the power of each load and of each slipping element
        (its friction, and its oil film's drag)."""
        F = np.zeros(self.n)
        p_loads = [ld.add_torques(t, w, phi, F) for ld in self.loads]
        p_fric: list[float] = []
        wl = w.tolist()
        for k, e in enumerate(self.friction):
            md = modes[k]
            idle = md == FREE or (free[k] and not e.one_way)
            if md == STUCK or (idle and e.drag == 0.0):
                p_fric.append(0.0)
                continue
            w_rel = e.w_rel(wl)
            tau = e.slip_torque(t, w_rel, md, free[k])
            if e.a != HOUSING:
                F[e.a] += tau
            F[e.b] -= tau
            p_fric.append(-tau * w_rel)
        return F, p_loads, p_fric

    def project(self, w: Vector, stuck: tuple[int, ...]) -> Vector:
        """Speeds nearest to w (in kinetic-energy norm) that satisfy every active constraint."""
        sys = self.system(stuck)
        if sys.G.shape[0] == 0:
            return w
        return np.asarray(w - sys.P @ (sys.G @ w), dtype=float)
