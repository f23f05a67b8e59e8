"""Mesh losses of the gear sets: each set's meshes deliver only ``efficiency`` of the power
that passes through them, in the frame of the set's carrier (the housing for a fixed-axis
gear), whichever way it flows.

For a constraint row c (Willis: sun 1, ring k, carrier −(1+k); a gear: 1, −ratio) carrying
the multiplier lambda, the set's torque on member m is t_m = −lambda·c_m and the power its
meshes deliver to m, in the carrier frame, is P_m = t_m·(w_m − w_carrier); the members' P_m
sum to zero (the kinematic row). A member with P_m > 0 is where the power leaves the
meshes: it gets (1 − loss)·t_m, the carrier the reaction, so the pair dissipates loss·P_m:

    dF_m = −loss·t_m,   dF_carrier = +loss·t_m,   P_loss = loss·P_m        (loss = 1 − eta)

lambda is the lossless set's (a second-order error in the loss, a per cent of a per cent);
the dissipated power is exactly the power of the torques applied. Below a rolling speed of
W_ROLL the loss fades linearly to zero: which member the power leaves by is undefined at
standstill, and a loss torque that flipped there with the sign of a rounding error would make
a stalled gear set chatter (a regularised Coulomb law, as for any friction at zero speed).
A set turning as a block (direct drive) has no rolling speed and no loss; the loss follows
the power flow of each gear because the members that carry torque, and their speeds, are the
gear's.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from gbtest.equations import Values, equation

W_ROLL = 1.0  # rad/s of rolling speed above which a mesh loses its full share [E]


@equation
def mesh_loss(
    row: Values, n: int, lam: float, carrier: int, loss: float, w: Values, dF: NDArray[np.float64]
) -> float:
    """Add the loss torques of one set (its constraint row over the n shafts, multiplier
    lam) to dF; return the power dissipated, W. ``carrier`` −1: the housing."""
    if loss == 0.0 or lam == 0.0:
        return 0.0
    wc = w[carrier] if carrier >= 0 else 0.0
    p = 0.0
    for m in range(n):
        c = row[m]
        if c == 0.0 or m == carrier:
            continue
        t_m = -lam * c
        v = w[m] - wc
        p_m = t_m * v
        if p_m > 0.0:
            fade = min(abs(v) / W_ROLL, 1.0)
            d = -loss * fade * t_m
            dF[m] += d
            if carrier >= 0:
                dF[carrier] -= d
            p += loss * fade * p_m
    return p
