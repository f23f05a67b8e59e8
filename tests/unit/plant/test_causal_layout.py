"""The one table of packed columns (gbtest.plant.causal_layout): each array's columns are
named once, each name a column of its own, and the recorded outputs are where causal.py
reads them."""

from __future__ import annotations

import numpy as np
from support import ROOT

from gbtest.plant import causal_layout as L
from gbtest.plant.causal import CausalPlant
from gbtest.scenario.load import load_scenario

PAPER = load_scenario(ROOT / "scenarios" / "paper_n12.toml")

# width constant -> the columns of that array
GROUPS = {
    "FI_WIDTH": ("FI_A", "FI_B", "FI_ONE_WAY", "FI_SOURCE", "FI_SOURCE_INDEX", "FI_TYRE",
                 "FI_HEAT"),
    "FR_WIDTH": ("FR_CGEO", "FR_PEAK", "FR_FN_MAX", "FR_LOW", "FR_SHARE", "FR_TRANSFER",
                 "FR_DRAG", "FR_DRAG_MAX", "FR_MU_K", "FR_MU_FAULT", "FR_DRAG_REF",
                 "FR_DRAG_MAX_REF"),
    "MU_WIDTH": ("MU_N", *(f"MU_W+{i}" for i in range(L.MU_POINTS)),
                 *(f"MU_MU+{i}" for i in range(L.MU_POINTS)), "MUP_N",
                 *(f"MUP_X+{i}" for i in range(L.MUP_POINTS)),
                 *(f"MUP_K+{i}" for i in range(L.MUP_POINTS)), "MUT_N",
                 *(f"MUT_X+{i}" for i in range(L.MUT_POINTS)),
                 *(f"MUT_K+{i}" for i in range(L.MUT_POINTS))),
    "DRAG_I_WIDTH": ("DRAG_SHAFT", "DRAG_HEAT"),
    "DRAG_R_WIDTH": ("DRAG_D1", "DRAG_D2"),
    "CON_I_WIDTH": ("CON_CARRIER", "CON_HEAT"),
    "CON_R_WIDTH": ("CON_LOSS",),
    "ENG_I_WIDTH": ("ENG_SHAFT", "ENG_N_FULL", "ENG_N_DRAG", "ENG_N_PEDAL", "ENG_BODY",
                    "ENG_WHEELS"),
    "ENG_R_WIDTH": ("ENG_W_IDLE", "ENG_K_IDLE", "ENG_W_STALL", "ENG_W_CUT", "ENG_W_BAND",
                    "ENG_V_MAX", "ENG_V_BAND", "ENG_SLIP_MAX", "ENG_SLIP_BAND", "ENG_ROAD_RADIUS"),
    "CONV_I_WIDTH": ("CONV_IMPELLER", "CONV_TURBINE", "CONV_N_CAPACITY", "CONV_N_RATIO",
                     "CONV_HEAT"),
    "VEH_I_WIDTH": ("VEH_SHAFT",),
    "VEH_R_WIDTH": ("VEH_MASS", "VEH_RADIUS", "VEH_CW_AREA", "VEH_RHO_AIR"),
    "SD_I_WIDTH": ("SD_A", "SD_B"),
    "SD_R_WIDTH": ("SD_C", "SD_D", "SD_PHI_REL0"),
    "PUMP_I_WIDTH": ("PUMP_SHAFT", "PUMP_NODE"),
    "PUMP_R_WIDTH": ("PUMP_TORQUE", "PUMP_DISPLACEMENT", "PUMP_LEAKAGE", "PUMP_SHARE",
                     "PUMP_K_DRAIN", "PUMP_Q_DRAIN_MAX", "PUMP_P_MAX", "PUMP_LEAK_REF"),
    "OP_I_WIDTH": ("OP_KIND", "OP_OUT", "OP_SUPPLY", "OP_PILOT"),
    "OP_R_WIDTH": ("OPR_P0", "OPR_GAIN", "OPR_P_MAX", "OPR_EDS", "OPR_K_SPILL", "OPR_BAND"),
    "EDS_WIDTH": ("EDS_RISING", "EDS_I_LOW", "EDS_I_HIGH", "EDS_P_MAX", "EDS_DECAY",
                  "EDS_STUCK"),
    "CYL_I_WIDTH": ("CYL_FEED", "CYL_CF_SHAFT"),
    "CYL_R_WIDTH": ("CYL_AREA", "CYL_F0", "CYL_K", "CYL_STROKE", "CYL_K_PACK", "CYL_LEAK",
                    "CYL_K_FEED", "CYL_CF", "CYL_K_EXHAUST", "CYL_R_LAM", "CYL_LEAK_REF",
                    "CYL_LEAK_EXTRA", "CYL_R_PER_NU"),
    "THERM_WIDTH": ("THERM_ON", "THERM_C", "THERM_G", "THERM_COOLANT", "VISC_ON", "VISC_A",
                    "VISC_B", "VISC_NU_REF", "VISC_BAND"),
    "OIL_WIDTH": ("OIL_T", "OIL_APPLIED"),
    "MV_R_WIDTH": ("MV_ON_DELAY", "MV_OFF_DELAY", "MV_TRAVEL", "MV_STUCK"),
    "MVS_WIDTH": ("MVS_POSITION", "MVS_TARGET", "MVS_START"),
}  # fmt: skip


def test_every_array_has_one_name_per_column() -> None:
    for width, names in GROUPS.items():
        cols = sorted(_column(name) for name in names)
        assert cols == list(range(getattr(L, width))), width
    assert L.MU_MU == L.MU_W + L.MU_POINTS and L.MUP_K == L.MUP_X + L.MUP_POINTS
    assert L.MUT_K == L.MUT_X + L.MUT_POINTS


def _column(name: str) -> int:
    """A name, or a table's point ``NAME+i`` (its i-th column from NAME)."""
    base, _, i = name.partition("+")
    return int(getattr(L, base)) + int(i or 0)


def test_the_packed_arrays_have_the_widths_of_the_layout() -> None:
    ar = CausalPlant(PAPER.network, PAPER.inputs).packed.arrays
    for key, width in (("fint", "FI_WIDTH"), ("freal", "FR_WIDTH"), ("fmu", "MU_WIDTH"),
                       ("eng_i", "ENG_I_WIDTH"), ("eng_r", "ENG_R_WIDTH"),
                       ("conv_i", "CONV_I_WIDTH"), ("veh_r", "VEH_R_WIDTH"),
                       ("sd_r", "SD_R_WIDTH"), ("pump_r", "PUMP_R_WIDTH"),
                       ("ops_i", "OP_I_WIDTH"), ("ops_r", "OP_R_WIDTH"),
                       ("eds_r", "EDS_WIDTH"), ("cyl_r", "CYL_R_WIDTH"),
                       ("mv_r", "MV_R_WIDTH"), ("drag_i", "DRAG_I_WIDTH"),
                       ("drag_r", "DRAG_R_WIDTH"), ("con_i", "CON_I_WIDTH"),
                       ("con_r", "CON_R_WIDTH"), ("therm_r", "THERM_WIDTH")):  # fmt: skip
        assert ar[key].shape[-1] == getattr(L, width), key
    assert ar["eng_tab"].shape == (L.ENG_TAB_ROWS, L.TAB)
    assert ar["conv_tab"].shape == (L.CONV_TAB_ROWS, L.TAB)


def test_the_named_outputs_are_the_columns_the_kernel_records() -> None:
    p = CausalPlant(PAPER.network, PAPER.inputs, closed_loop=True)
    out = p.advance(1.2, {})
    assert out["p/line"] == p.pnode[p.packed.nodes.index("line")]
    for c, cyl in enumerate(p.circuit.cylinders):
        assert out[f"p/{cyl.name}"] == p.pcyl[c]
        assert out[f"x/{cyl.name}"] == p.xcyl[c]
    for name, i in p.net.index.items():
        assert out[f"w/{name}"] == p.w[i]
    for j, name in enumerate(p.circuit.routing.mvs):
        assert out[f"pos/{name}"] == p.mv_s[j, L.MVS_POSITION]
    assert out["T/oil"] == p.oil[L.OIL_T]
    assert set(out) == set(p.out_col)
    tr = p.trace()  # the drivetrain blocks, sliced by the layout
    assert len(tr["t"]) == 1200 and tr["t"][-1] == 1.2  # the time column, OUT_T
    for k, e in enumerate(p.net.friction):
        assert tr[f"mode/{e.name}"][-1] == p.modes[k], e.name
    assert np.array_equal(tr["w/IN"][-1:], [p.w[p.net.index["IN"]]])
