"""The columns of the compiled acausal model's packed tables, named once: ``acausal_pack.py``
writes them, ``acausal_kernel.py`` reads them.

Two tables of the same rows hold every parameter: ``Z`` (int64, as ℤ) and ``R`` (float64,
as ℝ). A component has one row in both, in the section of its kind; the header rows say where
each section starts and how many rows it has. (Two tables, not one array per kind: the solver calls
the kernel some ten thousand times a run, and numba's dispatch costs about 0.13 µs per array
argument.) Besides them: ``MU``, each friction element's tables in the causal model's layout
(``causal_layout.MU_*``), and ``TAB``, the engine's and converter's curves as rows x, then y.

Integer constants, so that the compiled code sees them as literals (``section`` is marked an
equation so that the kernel's cache is stamped with this file: editing a column recompiles it).
"""

from __future__ import annotations

import numpy as np

from gbtest.equations import equation

# -- header rows -------------------------------------------------------------------------------
H_START = 0  # Z[H_START, S_*]: the section's first row
H_COUNT = 1  # Z[H_COUNT, S_*]: its number of rows
H_MISC = 2  # Z[H_MISC, M_*] and R[H_MISC, O_*]: the model's own numbers
FIRST_ROW = 3

# sections
S_NODE = 0  # every node of the circuit, in AcausalHydraulics.nodes order
S_PUMP = 1
S_ORIFICE = 2
S_REGULATOR = 3
S_VALVE = 4  # reducing valves, fixed and piloted
S_EDS = 5
S_CYL = 6
S_FRICTION = 7  # every friction element of the network, in its order
S_LOAD = 8  # every load of the network, in its order
S_CON = 9  # the gears and planetary sets
S_ROUTE = 10  # the routing table: rows as causal_layout.ROUTE_*, Z[row, c] the node feeding c
N_SECTIONS = 11

# Z[H_MISC]
M_N = 0  # shafts
M_IX0 = 1  # the hydraulic states: piston positions from here
M_IE0 = 2  # EDS set-point lags
M_IQ0 = 3  # the cumulative pump and sump volumes
M_IT = 4  # the oil's temperature
M_NS = 5  # hydraulic states
M_U_EDS = 6  # the inputs: the first EDS current's column
M_U_MV = 7  # the first MV position's (the selector's is U_SELECTOR)
M_THERMAL = 8  # 1: the temperature is a state (the circuit has [thermal])
M_VISC = 9  # 1: the viscosity follows it (the oil has a viscosity curve)
M_LOSSY = 10  # 1: some gear set has mesh losses
M_NMV = 11
M_WIDTH = 12

# R[H_MISC]: the oil, the sump
O_AIR = 0  # the air's fraction at 1 atm
O_POLY = 1  # its polytropic index
O_E_OIL = 2  # Pa, pure oil's bulk modulus
O_PL2 = 3  # Pa², the orifice law's laminar regularisation squared
O_CD = 4  # discharge coefficient
O_SQ = 5  # sqrt(2/rho)
O_DENSITY = 6  # kg/m³
O_EX_AREA = 7  # m², the exhaust a cylinder drains to when the routing feeds it nothing
O_WALTHER_A = 8
O_WALTHER_B = 9
O_NU_REF = 10  # mm²/s at the reference temperature
O_HEAT_C = 11  # J/K
O_COOLER_G = 12  # W/K
O_COOLANT = 13  # °C
O_WIDTH = 14

# the inputs, one value each per call: the selector (0-3, P R N D), the EDS currents, the MV
# positions, then every signal the network reads (their columns are in the rows that read them)
U_SELECTOR = 0

# -- nodes: R, Z --------------------------------------------------------------------------------
NODE_V = 0  # m³, its fixed volume (0: a cylinder chamber)
NODE_CYL = 0  # Z: the cylinder whose chamber it is (-1: none)

# -- pumps --------------------------------------------------------------------------------------
PUMP_SHAFT, PUMP_OUT = 0, 1
PUMP_SHARE = 0  # the share of its flow it delivers (the fault pump_delivery)
PUMP_FLOW = 1  # m³/rad
PUMP_LEAK_REF = 2  # m³/(s·Pa) at the reference temperature
PUMP_TORQUE = 3  # N·m per Pa
PUMP_RATIO = 4  # its viscosity ratio where the oil has no curve (held)

# -- orifices -----------------------------------------------------------------------------------
ORF_A, ORF_B = 0, 1  # nodes (-1: the sump)
ORF_AREA = 0  # m²

# -- regulators ---------------------------------------------------------------------------------
REG_NODE, REG_PILOT = 0, 1
REG_P0, REG_GAIN, REG_P_MAX, REG_BAND, REG_AREA = 0, 1, 2, 3, 4

# -- reducing valves ----------------------------------------------------------------------------
VAL_SUPPLY, VAL_OUT, VAL_PILOT = 0, 1, 2  # the pilot -1: a fixed set pressure
VAL_SET, VAL_GAIN, VAL_OFFSET, VAL_BAND, VAL_AREA = 0, 1, 2, 3, 4

# -- EDS ----------------------------------------------------------------------------------------
EDS_SUPPLY, EDS_OUT, EDS_RISING = 0, 1, 2
EDS_I_LOW = 0  # A, with the fault's offset
EDS_I_HIGH = 1
EDS_P_MAX = 2  # Pa
EDS_LAG = 3  # s, with the fault's factor
EDS_STUCK = 4  # Pa where a stuck spool holds (NaN: free)
EDS_BAND = 5
EDS_AREA = 6

# -- cylinders ----------------------------------------------------------------------------------
CYL_NODE = 0  # its chamber
CYL_FEED = 1  # its fixed feed node (-1: routed)
CYL_CF_SHAFT = 2  # the shaft of its centrifugal pressure (-1: none)
CYL_AREA = 0  # m²
CYL_F0 = 1  # N
CYL_K = 2  # N/m
CYL_STROKE = 3  # m
CYL_K_PACK = 4  # N/m
CYL_DAMPING = 5  # N·s/m
CYL_DEAD = 6  # m³
CYL_FEED_AREA = 7  # m²
CYL_LEAK_REF = 8  # m³/(s·Pa) at the reference temperature
CYL_LEAK_EXTRA = 9  # the fault leak's
CYL_R_PER_NU = 10  # Pa·s/m³ per m²/s: its passage's laminar resistance per viscosity
CYL_CF = 11  # Pa per (rad/s)²
CYL_R_FIXED = 12  # Pa·s/m³ and the viscosity ratio, held where the oil has no curve
CYL_RATIO_FIXED = 13

# -- friction elements --------------------------------------------------------------------------
FR_A, FR_B = 0, 1  # shafts (-1: the housing)
FR_ONE_WAY = 2  # 1: a freewheel that locks
FR_CYL = 3  # the cylinder whose pack force is its normal force (-1: a signal's)
FR_U_FN = 4  # else the input column of its f_normalized
FR_U_ROAD = 5  # a tyre: the input column of its road's grip (-1: no tyre)
FR_HEAT = 6  # 1: what it dissipates warms the oil
FR_FN_MAX = 0  # N
FR_CGEO = 1  # m
FR_PEAK = 2  # static over kinetic at zero slip, as it holds (FrictionElement.holding_peak)
FR_LOW = 3  # N·m, a freewheel's release torque
FR_DRAG_REF = 4  # its film's drag at the reference temperature (0: none)
FR_DRAG_MAX_REF = 5
FR_MU_FACTOR = 6  # the fault's
FR_TRANSFER = 7  # a tyre's load transfer
FR_DRAG_MAX_FIXED = 8  # drag_max where it has no drag

# -- loads --------------------------------------------------------------------------------------
LD_KIND = 0  # one of LOAD_*
LD_S0 = 1  # its shaft (engine, vehicle, drag, torque), impeller, a spring's flange a
LD_S1 = 2  # the turbine, a spring's flange b, the engine's road body (-1: no limiters)
LD_S2 = 3  # the engine's driven wheels
LD_U0 = 4  # input columns: the engine's pedal, the vehicle's grade, a torque's tau
LD_U1 = 5  # the engine's torque request
LD_HEAT = 6  # 1: what it dissipates warms the oil
LD_TAB = 7  # its first curve's x row in TAB (engine: full load, drag, pedal map; converter:
# capacity, ratio), the rows after it in that order
LD_N0, LD_N1, LD_N2 = 8, 9, 10  # the curves' points
LD_FLAG = 11  # a quadratic torque's both_directions
LOAD_ENGINE, LOAD_CONVERTER, LOAD_ROAD, LOAD_SPRING, LOAD_DRAG = 0, 1, 2, 3, 4
LOAD_TORQUE, LOAD_QUADRATIC = 5, 6
# R by kind
ENG_W_STALL, ENG_W_IDLE, ENG_K_IDLE, ENG_W_CUT, ENG_W_BAND = 0, 1, 2, 3, 4
ENG_RADIUS, ENG_V_MAX, ENG_V_BAND, ENG_SLIP_MAX, ENG_SLIP_BAND = 5, 6, 7, 8, 9
ROAD_MASS, ROAD_RADIUS, ROAD_CW_AREA, ROAD_RHO = 0, 1, 2, 3
SPRING_C, SPRING_D, SPRING_PHI0 = 0, 1, 2
DRAG_D1, DRAG_D2 = 0, 1
QUAD_TAU, QUAD_W = 0, 1

# -- gears and planetary sets -------------------------------------------------------------------
CON_CARRIER = 0  # Z: the shaft its meshes roll against (-1: the housing)
CON_HEAT = 1  # Z: 1: its meshes run in the oil
CON_LOSS = 0  # R: 1 - efficiency
CON_ROW = 1  # R: its row over the shafts from here

R_WIDTH = 16  # at least; more where a constraint row needs it
I_WIDTH = 12  # at least; more where the routing has more cylinders

# the mode state of a segment, st: the modes, then the simulator's free flags, then the
# cylinders' (AcausalHydraulics.free), each an int64 per element or cylinder


@equation
def section(Z: np.ndarray, s: int) -> tuple[int, int]:
    """The first row of section s and its number of rows."""
    return int(Z[H_START, s]), int(Z[H_COUNT, s])
