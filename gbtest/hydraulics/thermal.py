"""What the oil's temperature changes in the plant, in one place for both formulations.

Laminar flows scale with the inverse of the viscosity (the seals' and the pump's gap
leakage), a laminar feed passage's resistance and an oil film's drag with the viscosity,
a lining's friction coefficient by its temperature factor (docs/hydraulics.md §1.13). The
turbulent orifices do not depend on it. The values in the files hold at the oil's
reference temperature, where every factor is 1.
"""

from __future__ import annotations

from gbtest.hydraulics.circuit import Circuit
from gbtest.hydraulics.oil import laminar_resistance
from gbtest.mechanics.network import Network


def set_oil_temperature(circuit: Circuit, net: Network, temp_c: float) -> None:
    """Set every temperature-dependent parameter of the circuit and its drivetrain."""
    oil = circuit.oil
    w = oil.walther
    ratio = 1.0  # one viscosity: only the linings' temperature factors follow it
    if w is not None:
        nu = w.nu(temp_c)
        ratio = nu / w.nu_ref
        for cyl in circuit.cylinders:
            cyl.viscosity_ratio = ratio
            # per unit viscosity, then times it: as the causal kernel computes it
            per_nu = laminar_resistance(oil.density, 1.0, cyl.passage_length, cyl.passage_diameter)
            cyl.r_passage = per_nu * (nu * 1e-6)
        for pump in circuit.pumps:
            pump.viscosity_ratio = ratio
    for e in net.friction:
        e.set_oil(temp_c, ratio)
