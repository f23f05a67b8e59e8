"""The rest bus's engine controller, as the I/O unit reports it on ENG_1: the torque the
driver asks for, and the torque the engine gives under the gearbox controller's limit and the
road limiters (docs/hydraulics.md §2.4).

The engine's own equations (``gbtest.mechanics.engine``), compiled as the kernels are: in
Python its two evaluations a controller cycle cost about a twentieth of a lock-step cycle,
and the compiled call a fifth of that. The equations are held bit for bit to their Python
runs (tests/unit/plant/test_equations.py), and these torques to the engine's Python model
(tests/unit/run/test_engine_ecu.py), so the frames are those of the Python model. (A NaN
speed, which the plant never gives, is a NaN torque here, where Python may raise.)
"""

from __future__ import annotations

import numpy as np
from numba.extending import register_jitable

from gbtest.mechanics.engine import NO_LIMIT, Engine, engine_torque, road_cap
from gbtest.plant import causal_layout as L
from gbtest.plant.causal_pack import engine_tables
from gbtest.plant.jit import kernel


@register_jitable(inline="always", error_model="numpy")
def _torque_at(
    w: float, pedal: float, limit: float, cap: float,
    eng_i: np.ndarray, eng_r: np.ndarray, eng_tab: np.ndarray,
) -> float:  # fmt: skip
    """``Engine.torque_at`` of the packed engine, N·m."""
    full, drag, ped = L.ENG_TAB_FULL, L.ENG_TAB_DRAG, L.ENG_TAB_PEDAL
    return engine_torque(
        w, pedal, limit,
        eng_tab[full], eng_tab[full + 1], eng_i[L.ENG_N_FULL],
        eng_tab[drag], eng_tab[drag + 1], eng_i[L.ENG_N_DRAG],
        eng_tab[ped], eng_tab[ped + 1], eng_i[L.ENG_N_PEDAL],
        eng_r[L.ENG_W_STALL], eng_r[L.ENG_W_IDLE], eng_r[L.ENG_K_IDLE],
        eng_r[L.ENG_W_CUT], eng_r[L.ENG_W_BAND], cap,
    )[0]  # fmt: skip


def _torques(
    w: float,  # rad/s, the crankshaft
    pedal: float,  # 0..1, the demand after the engine controller's filter
    limit: float,  # N·m, what the gearbox controller allows (NO_LIMIT: nothing asked)
    w_body: float,  # rad/s, the road limiters' shafts: the body's, the driven wheels'
    w_wheels: float,
    eng_i: np.ndarray,  # causal_pack.engine_tables
    eng_r: np.ndarray,
    eng_tab: np.ndarray,
) -> tuple[float, float]:
    """(the driver's torque: pedal map and idle governor, no limit, no cap; the engine's
    torque: with the limit and the road limiters' cap), N·m."""
    driver = _torque_at(w, pedal, NO_LIMIT, 1.0, eng_i, eng_r, eng_tab)
    cap = 1.0
    if eng_i[L.ENG_BODY] >= 0:
        cap = road_cap(
            w_body, w_wheels, eng_r[L.ENG_ROAD_RADIUS], eng_r[L.ENG_V_MAX],
            eng_r[L.ENG_V_BAND], eng_r[L.ENG_SLIP_MAX], eng_r[L.ENG_SLIP_BAND],
        )[0]  # fmt: skip
    if cap == 1.0 and limit == NO_LIMIT:
        return driver, driver  # with no limit and no cap the two are one evaluation
    return driver, _torque_at(w, pedal, limit, cap, eng_i, eng_r, eng_tab)


torques = kernel(_torques)


class EngineEcu:
    """One engine's torques at the I/O unit's rate: ``torques(w, pedal, limit, w_body,
    w_wheels)``, as ``_torques``."""

    def __init__(self, engine: Engine) -> None:
        curves = (engine.full_load, engine.drag, engine.pedal_map)
        self._tables = engine_tables(engine, max(len(c.x) for c in curves))
        self.torques(0.0, 0.0, NO_LIMIT, 0.0, 0.0)  # compiled (or loaded) now, not in a loop

    def torques(
        self, w: float, pedal: float, limit: float, w_body: float, w_wheels: float
    ) -> tuple[float, float]:
        return torques(w, pedal, limit, w_body, w_wheels, *self._tables)  # type: ignore[no-any-return]
