"""Component equations are written once: the acausal formulation runs them as Python, the
causal kernel compiled, and the two give the same numbers bit for bit; the kernel's cache
follows an edit of any equation file."""

from __future__ import annotations

import ast
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numba import njit
from numba.core.caching import CacheImpl, UserWideCacheLocator
from support import ROOT

from gbtest import equations
from gbtest.equations import interp
from gbtest.hydraulics.circuit import (
    centrifugal_pressure,
    eds_setpoint,
    pack_force,
    piloted_setpoint,
    piston_load,
    pump_flow,
    pump_torque,
    regulator_setpoint,
)
from gbtest.hydraulics.oil import bulk_modulus, orifice_flow, passage_flow
from gbtest.mechanics.converter import converter_slopes, converter_torques
from gbtest.mechanics.engine import engine_torque, limiter_fraction, road_cap
from gbtest.mechanics.friction import (
    effective_mu,
    effective_mu_slope,
    engaging_mode,
    film_drag,
    holding_capacity,
    mu_linear,
    mu_slope,
    sliding_torque,
)
from gbtest.mechanics.loads import drag_torque, quadratic_torque, spring_damper_torque
from gbtest.mechanics.vehicle import road_load_at, road_load_slope, road_load_torque
from gbtest.plant import causal_kernel, jit
from gbtest.plant.causal import CausalPlant
from gbtest.scenario.load import load_scenario

RNG = np.random.default_rng(7)
FULL = ([0.0, 100.0, 300.0, 600.0], [200.0, 350.0, 420.0, 380.0])
DRAG = ([0.0, 100.0, 300.0, 600.0], [-10.0, -20.0, -35.0, -60.0])
ENG = (50.0, 80.0, 5.0)  # stall, idle (rad/s), idle gain
PEDAL = ([0.0, 0.5, 1.0], [0.0, 0.3, 1.0])
CAP = ([0.0, 0.5, 0.9, 1.0], [3e-3, 2.8e-3, 1.5e-3, 0.0])
RATIO = ([0.0, 0.5, 0.9, 1.0], [2.1, 1.5, 1.0, 1.0])
MU = ([0.0, 50.0, 200.0], [0.13, 0.12, 0.11])


def arrays(args: tuple[Any, ...]) -> tuple[Any, ...]:
    """The same arguments as the kernel passes them: tables as arrays."""
    return tuple(np.asarray(a, dtype=float) if isinstance(a, list) else a for a in args)


def cases() -> list[tuple[Callable[..., Any], Callable[[], tuple[Any, ...]]]]:
    u = RNG.uniform
    return [
        (interp, lambda: (*FULL, 4, u(-50.0, 700.0))),
        (
            engine_torque,
            lambda: (
                u(-10.0, 700.0),
                u(0.0, 1.0),
                u(-50.0, 500.0),
                *FULL,
                4,
                *DRAG,
                4,
                *PEDAL,
                3,
                50.0,
                80.0,
                5.0,
                u(550.0, 700.0),  # the rev limiter inside the range drawn
                10.0,
                u(0.0, 1.0),  # the road limiters' cap
            ),
        ),
        (limiter_fraction, lambda: (u(0.0, 80.0), 70.0, 0.5)),
        (film_drag, lambda: (u(-900.0, 900.0), 0.03, 3.0)),
        (drag_torque, lambda: (u(-700.0, 700.0), 0.01, 2e-5)),
        (effective_mu, lambda: (u(0.1, 1.2), u(0.05, 1.2), 0.2, float(RNG.choice([-1.0, 1.0])))),
        (road_cap, lambda: (u(-80.0, 80.0), u(-80.0, 80.0), 0.31, 69.4, 0.6, 1.5, 1.0)),
        (converter_torques, lambda: (u(-50.0, 400.0), u(-50.0, 400.0), *CAP, 4, *RATIO, 4)),
        (mu_linear, lambda: (*MU, 0, 0, 3, u(-10.0, 400.0))),
        (holding_capacity, lambda: (1.2, 0.13, 0.9, u(-100.0, 5000.0))),
        (sliding_torque, lambda: (0.9, u(-100.0, 5000.0), u(0.08, 0.14))),
        (engaging_mode, lambda: (u(-1e-7, 1e-7),)),
        (road_load_torque, lambda: (u(-20.0, 200.0), u(-0.3, 0.3), 1800.0, 0.31, 0.7, 1.2)),
        (road_load_at, lambda: (u(-20.0, 200.0), u(-0.3, 0.3), 1800.0, 0.31, 0.7, 1.2)),
        (spring_damper_torque, lambda: (u(-1.0, 1.0), u(-50.0, 50.0), 1e4, 20.0, 0.01)),
        (orifice_flow, lambda: (2e-6, 1e8, u(-1e6, 1e6))),
        (pump_flow, lambda: (u(0.0, 1.0), 3e-6, u(0.0, 700.0))),
        (pump_torque, lambda: (3e-6, u(0.0, 2e6))),
        (regulator_setpoint, lambda: (u(0.0, 1e6), 3e5, 2.0, 1.6e6)),
        (piloted_setpoint, lambda: (u(0.0, 1e6), 1.5, -2e4)),
        (eds_setpoint, lambda: (u(0.0, 1.2), 0.1, 1.0, 5e5, bool(u() > 0.5))),
        (centrifugal_pressure, lambda: (40.0, u(-700.0, 700.0))),
        (piston_load, lambda: (u(-1e-4, 3e-3), 300.0, 2e4, 2e-3, 5e7)),
        # the acausal kernel's besides
        (bulk_modulus, lambda: (u(-2e5, 3e6), 0.01, 1.3, 1.4e9)),
        (passage_flow, lambda: (2e-6, 1e8, u(0.0, 3e10), u(-1e6, 1e6))),
        (mu_slope, lambda: (*MU, 0, 0, 3, u(-10.0, 400.0))),
        (converter_slopes, lambda: (u(-50.0, 400.0), u(-50.0, 400.0), *CAP, 4, *RATIO, 4)),
        (road_load_slope, lambda: (u(-20.0, 200.0), 0.31, 0.7, 1.2)),
        (quadratic_torque, lambda: (u(-200.0, 200.0), 30.0, 100.0, bool(u() > 0.5))),
    ]


@pytest.mark.parametrize("fn, draw", cases(), ids=lambda c: getattr(c, "__name__", ""))
def test_compiled_equals_python_bit_for_bit(
    fn: Callable[..., Any], draw: Callable[[], tuple[Any, ...]]
) -> None:
    compiled = njit(fn)
    for _ in range(400):
        args = draw()
        py, nb = fn(*args), compiled(*arrays(args))
        assert np.array_equal(np.asarray(py, dtype=float), np.asarray(nb, dtype=float)), (
            fn.__name__,
            args,
        )


def test_engine_equation_matches_its_definition() -> None:
    """Against the engine's documented law, written out independently here."""
    for _ in range(200):
        w, pedal, limit = RNG.uniform(50.0, 650.0), RNG.uniform(0, 1), RNG.uniform(0, 500)
        cap = RNG.uniform(0.0, 1.2)
        full, drag = np.interp(w, *FULL), np.interp(w, *DRAG)
        rev = min(max((600.0 - w) / 20.0, 0.0), 1.0)  # the fuel cut at 600 rad/s
        driver = drag + min(np.interp(pedal, *PEDAL), rev, cap) * (full - drag)
        idle = drag + min(max(5.0 * (80.0 - w), 0.0), full - drag)
        expected = min(max(driver, idle), max(limit, drag))
        got = engine_torque(
            w, pedal, limit, *FULL, 4, *DRAG, 4, *PEDAL, 3, 50.0, 80.0, 5.0, 600.0, 20.0, cap
        )
        assert got[0] == pytest.approx(expected, rel=1e-12, abs=1e-9)


def test_equation_slopes_are_derivatives() -> None:
    """The slopes the acausal Jacobian uses, against central differences."""
    for fn, args, i in (
        (engine_torque, [420.0, 0.4, 1e9, *FULL, 4, *DRAG, 4, *PEDAL, 3, *ENG, 1e9, 5.0, 1.0], 0),
        (engine_torque, [60.0, 0.0, 1e9, *FULL, 4, *DRAG, 4, *PEDAL, 3, *ENG, 1e9, 5.0, 1.0], 0),
        # on the rev limiter's band
        (
            engine_torque,
            [595.0, 1.0, 1e9, *FULL, 4, *DRAG, 4, *PEDAL, 3, *ENG, 600.0, 20.0, 1.0],
            0,
        ),
        (limiter_fraction, [69.8, 70.0, 0.5], 0),
        (film_drag, [-250.0, 0.03, 3.0], 0),
        (drag_torque, [-300.0, 0.01, 2e-5], 0),
        (road_cap, [69.0 / 0.31, 69.0 / 0.31, 0.31, 69.4, 0.6, 1.5, 1.0], 0),  # speed-limited
        (orifice_flow, [2e-6, 1e8, 3e4], 2),
        (piston_load, [2.5e-3, 300.0, 2e4, 2e-3, 5e7], 0),
        (centrifugal_pressure, [40.0, 300.0], 1),
        (bulk_modulus, [3e5, 0.01, 1.3, 1.4e9], 0),
        (quadratic_torque, [-60.0, 30.0, 100.0, True], 0),
    ):
        h = 1e-6 * max(abs(args[i]), 1.0)
        up, down = list(args), list(args)
        up[i] += h
        down[i] -= h
        numeric = (fn(*up)[0] - fn(*down)[0]) / (2 * h)
        assert fn(*args)[1] == pytest.approx(numeric, rel=1e-6), fn.__name__


def test_the_acausal_slopes_are_derivatives() -> None:
    """The converter's, the road load's and a mu table's slopes against central differences."""
    h = 1e-5
    for wp, wt in ((300.0, 120.0), (150.0, 250.0), (200.0, 40.0)):
        slopes = converter_slopes(wp, wt, *CAP, 4, *RATIO, 4)
        for i, (dp, dt) in enumerate(((h, 0.0), (0.0, h))):
            up = converter_torques(wp + dp, wt + dt, *CAP, 4, *RATIO, 4)
            down = converter_torques(wp - dp, wt - dt, *CAP, 4, *RATIO, 4)
            for j in range(2):  # T_p, T_t
                numeric = (up[j] - down[j]) / (2 * h)
                assert slopes[2 * j + i] == pytest.approx(numeric, rel=1e-6, abs=1e-9)
    for w in (-40.0, 25.0):
        numeric = (road_load_torque(w + h, 0.1, 1800.0, 0.31, 0.7, 1.2)
                   - road_load_torque(w - h, 0.1, 1800.0, 0.31, 0.7, 1.2)) / (2 * h)  # fmt: skip
        assert road_load_slope(w, 0.31, 0.7, 1.2) == pytest.approx(numeric, rel=1e-6)
    for w in (20.0, 120.0, 300.0):
        numeric = (mu_linear(*MU, 0, 0, 3, w + h) - mu_linear(*MU, 0, 0, 3, w - h)) / (2 * h)
        assert mu_slope(*MU, 0, 0, 3, w) == pytest.approx(numeric, rel=1e-6)


def test_the_tyre_coefficient_slope_is_its_derivative() -> None:
    for direction in (1.0, -1.0):
        h = 1e-7
        numeric = (effective_mu(0.9 + h, 0.8, 0.2, direction) - effective_mu(0.9 - h, 0.8, 0.2,
                   direction)) / (2 * h)  # fmt: skip
        assert effective_mu_slope(0.9, 0.8, 0.2, direction) == pytest.approx(numeric, rel=1e-6)


def test_no_component_equation_is_written_in_the_kernel() -> None:
    """The kernel calls the components' equations; it spells none of their laws itself."""
    src = (ROOT / "gbtest" / "plant" / "causal_kernel.py").read_text()
    tree = ast.parse(src)
    called = {n.func.id for n in ast.walk(tree) if isinstance(n, ast.Call)
              and isinstance(n.func, ast.Name)}  # fmt: skip
    for fn in (engine_torque, converter_torques, road_load_at, spring_damper_torque,
               holding_capacity, sliding_torque, engaging_mode, orifice_flow, pump_flow,
               pump_torque, eds_setpoint, regulator_setpoint, piloted_setpoint,
               centrifugal_pressure, piston_load, pack_force, mu_linear):  # fmt: skip
        assert fn.__name__ in called, fn.__name__
    # the literal g and 2π and the pedal map's idle law are not repeated
    assert "9.80665" not in src and "2.0 * math.pi" not in src and "ENG_K_IDLE] * (" not in src
    assert "FR_CGEO] * fn" not in src  # the sliding torque is friction's equation


def test_the_kernel_cache_follows_an_equation_file(tmp_path: Path) -> None:
    """numba stamps a cached kernel with its own file only; gbtest's stamp adds every file
    that holds an equation, so an edited component recompiles the kernel."""
    paper = load_scenario(ROOT / "scenarios" / "paper_n12.toml")
    built = causal_kernel.kernel_for(CausalPlant(paper.network, paper.inputs).packed.structure)
    # in the checkout's __pycache__, and in the user's cache where that cannot be written
    locators = [jit._InTreeLocator(built.py_func, causal_kernel.__file__),
                jit._UserWideLocator(built.py_func, causal_kernel.__file__)]  # fmt: skip
    before = [loc.get_source_stamp() for loc in locators]
    eq_file = next(iter(sorted(equations.SOURCES)))
    st = os.stat(eq_file)
    try:
        os.utime(eq_file, (st.st_atime, st.st_mtime + 10.0))
        assert all(loc.get_source_stamp() != b for loc, b in zip(locators, before, strict=True))
    finally:
        os.utime(eq_file, (st.st_atime, st.st_mtime))
    assert [loc.get_source_stamp() for loc in locators] == before
    order = CacheImpl._locator_classes
    assert order.index(jit._UserWideLocator) < order.index(UserWideCacheLocator)
    assert len(equations.SOURCES) >= 8
