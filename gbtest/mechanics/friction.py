"""Friction elements with the Modelica Standard Library stick/slip semantics.

Sign convention (MSL ``PartialCompliantWithRelativeStates``): ``w_rel = w_b - w_a``; the element
applies ``+tau`` to the body at flange a and ``-tau`` to the body at flange b, so a positive tau
opposes a positive slip. A brake is a clutch whose flange a is the housing.

Modes follow ``PartialFriction``: FREE (normal force <= 0), FORWARD (w_rel > 0), STUCK (w_rel = 0,
the torque is whatever the constraint needs, up to ``tau0_max = peak * mu(0) * cgeo * fn``) and
BACKWARD (w_rel < 0). A one-way clutch (freewheel in parallel with a brake) is FORWARD while it
overruns and STUCK while it blocks.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from gbtest.equations import Values, equation
from gbtest.signals import Signal

FREE = 2
FORWARD = 1
STUCK = 0
BACKWARD = -1

MODE_NAMES = {FREE: "free", FORWARD: "forward", STUCK: "stuck", BACKWARD: "backward"}

HOUSING = -1  # shaft index of the housing (speed 0)

# A sliding element whose slip is this small (rad/s) and decelerating is taken as re-sticking;
# an engaging element with less slip than this starts stuck.
W_ZERO = 1e-8

# MSL OneWayClutch: a disengaged freewheel still releases only above this fraction of its
# engaged static capacity, so that "locked with zero normal force" stays well defined.
OWC_EPS0 = 1e-4


@equation
def mu_linear(ws: Values, mus: Values, iw: int, imu: int, n: int, w_rel: float) -> float:
    """Friction coefficient at slip speed w_rel (rad/s) from n points, the slip speeds
    ws[iw:iw+n] and coefficients mus[imu:imu+n]: linear between them, extrapolated linearly
    beyond (MSL v4.0). (Offsets, not slices: the kernel's packed rows stay views-free.)"""
    if n == 1:
        return float(mus[imu])
    i = 0
    while i < n - 2 and w_rel > ws[iw + i + 1]:
        i += 1
    w0, w1 = ws[iw + i], ws[iw + i + 1]
    m0, m1 = mus[imu + i], mus[imu + i + 1]
    return float(m0 + (m1 - m0) * (w_rel - w0) / (w1 - w0))


@equation
def mu_slope(ws: Values, mus: Values, iw: int, imu: int, n: int, w_rel: float) -> float:
    """d(mu_linear)/d(w_rel) on the segment mu_linear reads at w_rel (0 for one point)."""
    if n == 1:
        return 0.0
    i = 0
    while i < n - 2 and w_rel > ws[iw + i + 1]:
        i += 1
    return float((mus[imu + i + 1] - mus[imu + i]) / (ws[iw + i + 1] - ws[iw + i]))


@equation
def held_linear(xs: Values, ys: Values, ix: int, iy: int, n: int, x: float) -> float:
    """A factor table's value at x: linear between its n points, held at its ends (no
    extrapolation, unlike a mu table)."""
    return mu_linear(xs, ys, ix, iy, n, min(max(x, xs[ix]), xs[ix + n - 1]))


@equation
def viscous_drag(drag: float, drag_max: float, ratio: float) -> tuple[float, float]:
    """An oil film's drag coefficient and the level it reaches, at the reference oil's values
    and a viscosity this ratio of the reference's: the coefficient by r (a viscous film), the
    level by r^(1/4) [E] (the film thins at high slip: 1.6 times warm at 20 °C, 3 at -20 °C)."""
    return drag * ratio, drag_max * ratio**0.25


@equation
def engaging_mode(w_rel: float) -> int:
    """The mode of an element whose normal force just rose above zero at slip w_rel."""
    return FORWARD if w_rel > W_ZERO else (BACKWARD if w_rel < -W_ZERO else STUCK)


@equation
def sliding_torque(cgeo: float, fn: float, mu: float) -> float:
    """The size of a sliding element's torque, MSL tau = cgeo·fn·mu (N·m; cgeo in m, fn in N);
    zero without normal force. It opposes the slip."""
    return cgeo * fn * mu if fn > 0.0 else 0.0


@equation
def holding_capacity(peak: float, mu0: float, cgeo: float, fn: float) -> float:
    """Largest torque a stuck clutch or brake holds, N·m: peak · mu(0) · cgeo · max(fn, 0)."""
    return peak * mu0 * cgeo * max(fn, 0.0)


@equation
def effective_mu(mu: float, road: float, transfer: float, direction: float) -> float:
    """Friction coefficient of a tyre on its road, with the load its own force transfers onto
    its axle: the axle's normal force is fn·(1 + direction·transfer·mu_eff), so that
    mu_eff = road·mu / (1 − direction·transfer·road·mu). ``road``: the road's grip over dry
    asphalt's; ``transfer``: centre-of-gravity height over wheelbase (> 0 on the rear axle);
    ``direction`` +1 while the tyre drives, −1 while it brakes. A clutch has road 1 and
    transfer 0: its mu is unchanged (bit for bit)."""
    m = road * mu
    return m / (1.0 - direction * transfer * m)


@equation
def effective_mu_slope(mu: float, road: float, transfer: float, direction: float) -> float:
    """d(effective_mu)/d(mu)."""
    den = 1.0 - direction * transfer * road * mu
    return road / (den * den)


@equation
def film_drag(w_rel: float, d: float, tau_max: float) -> tuple[float, float]:
    """The oil film's drag of a slipping wet pack, N·m in the MSL sign (opposing w_rel,
    rad/s), and its slope: d·w_rel at small slip, levelling off towards tau_max (N·m) as the
    film thins out at high slip, d·w/(1 + d·|w|/tau_max)."""
    if d == 0.0:
        return 0.0, 0.0
    den = 1.0 + d * abs(w_rel) / tau_max
    return d * w_rel / den, d / (den * den)


@dataclass
class MuTable:
    """Friction coefficient over slip speed |w_rel| (rad/s), linear with linear extrapolation."""

    w: list[float]
    mu: list[float]

    def __call__(self, w_rel: float) -> float:
        return mu_linear(self.w, self.mu, 0, 0, len(self.w), w_rel)

    def slope(self, w_rel: float) -> float:
        return mu_slope(self.w, self.mu, 0, 0, len(self.w), w_rel)

    def clamped(self, x: float) -> float:
        """The value at x held within the table's ends (a factor over temperature or load:
        no extrapolation)."""
        return held_linear(self.w, self.mu, 0, 0, len(self.w), x)


def unit_factor() -> MuTable:
    return MuTable([0.0], [1.0])


@dataclass
class FrictionElement:
    """Clutch, brake or one-way clutch between shafts a and b (a may be the housing)."""

    name: str
    kind: str  # "clutch" | "brake" | "one_way_clutch" | "tyre"
    a: int
    b: int
    fn_max: float  # N
    cgeo: float  # m, N_faces * mean radius
    peak: float  # static / kinetic friction at zero slip
    mu_pos: MuTable
    f_normalized: Signal  # 0..1
    freewheel: str | None = None  # name of the freewheel of a one-way clutch, e.g. "FF"
    # Plant faults (gbtest.plant.faults.PLANT_FAULTS): worn linings scale the friction coefficient,
    # sliding and static alike; a failed freewheel no longer locks (the brake still works).
    mu_factor: float = 1.0
    freewheel_failed: bool = False
    # A tyre (gbtest.mechanics.tyre): the road's grip factor and the load transfer onto its
    # axle (effective_mu); a clutch, brake or freewheel has neither.
    road: Signal | None = None
    transfer: float = 0.0
    # The oil film's drag while the plates slip (open or applied): film_drag, N·m (a wet
    # clutch's open drag; docs/mechanics.md §4.3)
    drag: float = 0.0  # N·m·s/rad at small slip, at the oil's temperature now
    drag_max: float = 1.0  # N·m it levels off towards
    # The friction characteristic besides slip (docs/mechanics.md §4.5): factors on mu over
    # the oil temperature (°C) and over the normal force's fraction of fn_max (the face
    # pressure), each held at its ends; one point of 1.0: none (the MSL elements).
    mu_temperature: MuTable = field(default_factory=unit_factor)
    mu_pressure: MuTable = field(default_factory=unit_factor)
    # the file's drag and drag_max, at the oil's reference temperature
    drag_ref: tuple[float, float] | None = None
    k_temp: float = 1.0  # mu_temperature at the oil's temperature now

    def set_oil(self, temp_c: float, viscosity_ratio: float) -> None:
        """The oil is at temp_c, its viscosity this ratio of the reference's: the film's drag
        as viscous_drag says, mu by its temperature factor."""
        if self.drag_ref is None:
            self.drag_ref = (self.drag, self.drag_max)
        d, d_max = self.drag_ref
        if d != 0.0:
            self.drag, self.drag_max = viscous_drag(d, d_max, viscosity_ratio)
        tab = self.mu_temperature
        self.k_temp = tab.mu[0] if len(tab.w) == 1 else tab.clamped(temp_c)

    def load_factor(self, fn: float) -> float:
        """mu_pressure at this normal force (N)."""
        if len(self.mu_pressure.w) == 1:
            return self.mu_pressure.mu[0]
        return self.mu_pressure.clamped(fn / self.fn_max)

    @property
    def rolls(self) -> bool:
        """A tyre: stuck while it rolls, at every start."""
        return self.kind == "tyre"

    @property
    def one_way(self) -> bool:
        """A freewheel in parallel with the brake that locks; a failed one leaves a brake."""
        return self.kind == "one_way_clutch" and not self.freewheel_failed

    def mu(self, w_rel: float, fn: float = 0.0) -> float:
        """Friction coefficient at slip speed |w_rel| (rad/s) and normal force fn (N), at the
        oil's temperature, with the fault's factor."""
        return self.mu_factor * self.k_temp * self.load_factor(fn) * self.mu_pos(w_rel)

    def mu_at(self, t: float, w_rel: float, direction: int) -> float:
        """The coefficient that multiplies cgeo·fn at slip |w_rel| while the element's torque
        has this sign (FORWARD +, BACKWARD −): a tyre's includes its road and load transfer."""
        mu = self.mu(w_rel, self.fn(t))
        if self.road is None:
            return mu
        return effective_mu(mu, self.road.value(t), self.transfer, float(direction))

    def w_rel(self, w: list[float]) -> float:
        wa = w[self.a] if self.a >= 0 else 0.0
        return w[self.b] - wa

    def fn(self, t: float) -> float:
        return self.fn_max * self.f_normalized.value(t)

    @property
    def holding_peak(self) -> float:
        """Static over kinetic friction at zero slip as the element holds. MSL jumps from a
        freewheel's low capacity to peak·tau0 on engagement; a normal force that rises from
        zero (a cylinder filling) would then release the freewheel for an instant, so a
        one-way clutch holds at least 1 + OWC_EPS0 times its sliding torque."""
        return max(self.peak, 1.0 + OWC_EPS0) if self.one_way else self.peak

    @property
    def release_torque(self) -> float:
        """A freewheel's own release threshold without normal force, N·m (not a lining: no
        mu_factor)."""
        return OWC_EPS0 * self.mu_pos(0.0) * self.cgeo * self.fn_max

    def tau0_max(self, t: float, free: bool, direction: int = FORWARD) -> float:
        """Largest torque the element holds while stuck, N·m, for a torque of this sign
        (only a tyre's depends on it)."""
        if self.one_way:
            low = self.release_torque
            if free:
                return low
            fn = self.fn(t)
            return max(holding_capacity(self.holding_peak, self.mu(0.0, fn), self.cgeo, fn), low)
        if self.road is None:
            fn = self.fn(t)
            return holding_capacity(self.holding_peak, self.mu(0.0, fn), self.cgeo, fn)
        # a tyre at its grip limit transfers the load of its static peak force
        road = self.road.value(t)
        mu_s = effective_mu(self.holding_peak * self.mu(0.0), road, self.transfer, direction)
        return holding_capacity(1.0, mu_s, self.cgeo, self.fn(t))

    def sliding_torque(self, t: float, w_rel: float, mode: int) -> float:
        """MSL ``tau = cgeo * fn * mu`` with the sign of the sliding direction, N·m."""
        fn = self.fn(t)
        if mode == FREE or fn <= 0.0:
            return 0.0
        if mode == FORWARD:
            return sliding_torque(self.cgeo, fn, self.mu_at(t, w_rel, FORWARD))
        if mode == BACKWARD:
            return -sliding_torque(self.cgeo, fn, self.mu_at(t, -w_rel, BACKWARD))
        return 0.0

    def slip_torque(self, t: float, w_rel: float, mode: int, free: bool) -> float:
        """What the element carries while it is not stuck: its sliding torque (none while
        it is free, but a freewheel's) and its oil film's drag, N·m in the MSL sign."""
        tau = film_drag(w_rel, self.drag, self.drag_max)[0]
        if mode != FREE and not (free and not self.one_way):
            tau += self.sliding_torque(t, w_rel, mode)
        return tau

    def sliding_slope(self, t: float, w_rel: float, mode: int) -> float:
        """d(sliding torque)/d(w_rel), N·m·s/rad."""
        fn = self.fn(t)
        if mode == FREE or fn <= 0.0:
            return 0.0
        x = w_rel if mode == FORWARD else -w_rel
        k = self.mu_factor * self.k_temp * self.load_factor(fn)
        slope = self.cgeo * fn * k * self.mu_pos.slope(x)
        if self.road is None:
            return slope
        return slope * effective_mu_slope(self.mu(x), self.road.value(t), self.transfer, mode)
