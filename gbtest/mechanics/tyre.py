"""The driven axle's tyres on the road: a friction element between the driven wheels and the
vehicle's body, with the normal force of the axle and the load that traction transfers.

    F_z     = m·g·(psi·cos(theta) + (h/L)·sin(theta)) + (h/L)·F_x      (rear axle, N)
    F_x     = mu(slip)·road·F_z          while the tyre slips
    |F_x|  <= peak·mu(0)·road·F_z        while it rolls (the element is stuck)

with psi the static share of the weight on the axle, h the centre of gravity's height, L the
wheelbase, theta = atan(grade) and road the road's grip over dry asphalt's (input
``road/friction``). Solved for F_x, the transfer term is a factor on the coefficient,
``effective_mu`` in ``friction.py``: mu/(1 − (h/L)·mu) while the tyre drives, mu/(1 + (h/L)·mu)
while it brakes (Gillespie, *Fundamentals of Vehicle Dynamics*, the traction-limited
acceleration of a rear-driven car; docs/mechanics.md §4).

What it leaves out, and why: the slip below the peak (a real tyre creeps a few per cent
while it rolls; here it rolls without slip until the peak force) and the slip *ratio* (the
table is over slip speed): both matter to ABS and traction-control studies, not to a shift's
torque path. The pitch of the body is quasi-static (no suspension lag), and the aerodynamic
drag transfers no load.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from gbtest.mechanics.friction import FrictionElement, MuTable
from gbtest.signals import Signal
from gbtest.units import G


@dataclass
class AxleLoad(Signal):
    """The axle's static normal force over m·g on a grade: psi·cos(theta) + (h/L)·sin(theta)."""

    grade: Signal
    share: float  # psi, of the weight on level road
    transfer: float  # h/L

    def value(self, t: float) -> float:
        theta = math.atan(self.grade.value(t))
        return self.share * math.cos(theta) + self.transfer * math.sin(theta)

    def discontinuities(self, t0: float, t1: float) -> list[float]:
        return self.grade.discontinuities(t0, t1)


def driven_tyres(
    name: str,
    body: int,
    wheels: int,
    mass: float,
    radius: float,
    share: float,
    transfer: float,
    mu: MuTable,
    peak: float,
    grade: Signal,
    road: Signal,
) -> FrictionElement:
    """The tyres of the driven axle as one friction element: flange a the body, b the wheels,
    so that a positive slip (wheels faster than the road) is the tyre driving."""
    return FrictionElement(
        name,
        "tyre",
        body,
        wheels,
        fn_max=mass * G,
        cgeo=radius,
        peak=peak,
        mu_pos=mu,
        f_normalized=AxleLoad(grade, share, transfer),
        road=road,
        transfer=transfer,
    )
