"""The columns of the causal model's packed arrays, named once: ``causal_pack.py`` writes
them, the compiled step (``causal_kernel.py`` and the component functions it calls) reads
them, ``causal.py`` reads the recorded outputs.

Integer constants, so that the compiled code sees them as literals. Each group is one array;
``*_WIDTH`` is its number of columns.
"""

from __future__ import annotations

from gbtest.equations import equation

# -- inputs, one row per step: these, then one column per EDS current (A), then one per MV
# command (0/1), in the circuit's order --------------------------------------------------------
INPUT_COLUMNS = ("pedal", "T/request", "brake", "road/grade", "selector", "road/friction")
IN_PEDAL = 0  # 0..1
IN_T_REQUEST = 1  # N·m, the engine torque limit
IN_BRAKE = 2  # 0..1
IN_GRADE = 3  # rise/run
IN_SELECTOR = 4  # P R N D as 0 1 2 3
IN_ROAD = 5  # the road's grip over dry asphalt's
IN_EDS = 6  # the first EDS current

# -- friction elements: fint[k] (integers), freal[k], fmu[k] ------------------------------------
FI_A = 0  # shaft at flange a (-1: the housing)
FI_B = 1  # shaft at flange b
FI_ONE_WAY = 2  # 1: a freewheel that locks
FI_SOURCE = 3  # what drives its normal force: one of SRC_*
FI_SOURCE_INDEX = 4  # the cylinder, for SRC_CYLINDER
FI_TYRE = 5  # 1: a tyre, its mu scaled by the road and its load transfer (effective_mu)
FI_HEAT = 6  # 1: what it dissipates warms the gearbox oil
FI_WIDTH = 7
SRC_CYLINDER = 0  # the pack force of a cylinder
SRC_BRAKE = 1  # fn_max times the brake pedal
SRC_ROLLING = 2  # fn_max times cos(atan(grade)): the vehicle's rolling resistance
SRC_AXLE = 3  # fn_max times the axle's share on the grade (tyre.AxleLoad)

FR_CGEO = 0  # m
FR_PEAK = 1  # static over kinetic friction at zero slip
FR_FN_MAX = 2  # N
FR_LOW = 3  # N·m, the capacity of a freewheel without normal force
FR_SHARE = 4  # a tyre's static share of the weight on its axle
FR_TRANSFER = 5  # a tyre's centre-of-gravity height over wheelbase
FR_DRAG = 6  # N·m·s/rad: the oil film's drag while it slips (friction.film_drag)
FR_DRAG_MAX = 7  # N·m
FR_MU_K = 8  # mu's factor now: the fault's mu_factor times the oil temperature's
FR_MU_FAULT = 9  # the fault's mu_factor
FR_DRAG_REF = 10  # FR_DRAG and FR_DRAG_MAX at the oil's reference temperature
FR_DRAG_MAX_REF = 11
FR_WIDTH = 12

MU_POINTS = 8  # at most this many points in a mu table
MU_N = 0  # the number of points
MU_W = 1  # slip speeds from here (rad/s), MU_POINTS of them
MU_MU = MU_W + MU_POINTS  # the friction coefficients (times FR_MU_K where read)
MUP_POINTS = 4  # at most this many points in a mu_pressure table
MUP_N = MU_MU + MU_POINTS  # mu_pressure: the number of points, then fn / fn_max, factors
MUP_X = MUP_N + 1
MUP_K = MUP_X + MUP_POINTS
MUT_POINTS = 6  # at most this many points in a mu_temperature table
MUT_N = MUP_K + MUP_POINTS  # mu_temperature: the number of points, then °C, factors
MUT_X = MUT_N + 1
MUT_K = MUT_X + MUT_POINTS
MU_WIDTH = MUT_K + MUT_POINTS

# -- spin losses: drag_i[d], drag_r[d] (mechanics.loads.Drag) ----------------------------------
DRAG_SHAFT = 0
DRAG_HEAT = 1  # 1: in the gearbox oil
DRAG_I_WIDTH = 2
DRAG_D1 = 0  # N·m·s/rad
DRAG_D2 = 1  # N·m·s²/rad²
DRAG_R_WIDTH = 2

# -- gears and planetary sets: con_i[j], con_r[j], and their rows over the shafts, con_g[j] --
CON_CARRIER = 0  # the shaft its meshes roll against (-1: the housing, a fixed-axis gear)
CON_HEAT = 1  # 1: its meshes run in the gearbox oil
CON_I_WIDTH = 2
CON_LOSS = 0  # 1 - its meshes' efficiency (gbtest.mechanics.mesh)
CON_R_WIDTH = 1

# -- engine: eng_i, eng_r, and its curves as rows (x, then y) of eng_tab ------------------------
TAB = 32  # at most this many points in a curve
ENG_SHAFT = 0
ENG_N_FULL = 1  # points of each curve
ENG_N_DRAG = 2
ENG_N_PEDAL = 3
ENG_BODY = 4  # the shafts the road limiters read (engine.road_cap; -1: none)
ENG_WHEELS = 5
ENG_I_WIDTH = 6
ENG_W_IDLE = 0  # rad/s
ENG_K_IDLE = 1  # N·m per rad/s
ENG_W_STALL = 2  # rad/s
ENG_W_CUT = 3  # rad/s, the rev limiter
ENG_W_BAND = 4  # rad/s
ENG_V_MAX = 5  # m/s, the speed limiter
ENG_V_BAND = 6  # m/s
ENG_SLIP_MAX = 7  # m/s, traction control
ENG_SLIP_BAND = 8  # m/s
ENG_ROAD_RADIUS = 9  # m
ENG_R_WIDTH = 10
ENG_TAB_FULL = 0  # rows x, y: full-load torque over speed
ENG_TAB_DRAG = 2  # drag torque over speed
ENG_TAB_PEDAL = 4  # torque fraction over pedal
ENG_TAB_ROWS = 6

# -- converter: conv_i, its curves in conv_tab ------------------------------------------------
CONV_IMPELLER = 0
CONV_TURBINE = 1
CONV_N_CAPACITY = 2
CONV_N_RATIO = 3
CONV_HEAT = 4  # 1: its losses warm the gearbox oil
CONV_I_WIDTH = 5
CONV_TAB_CAPACITY = 0  # rows x, y: capacity factor over speed ratio
CONV_TAB_RATIO = 2  # torque ratio over speed ratio
CONV_TAB_ROWS = 4

# -- vehicle (road load): veh_i, veh_r --------------------------------------------------------
VEH_SHAFT = 0
VEH_I_WIDTH = 1
VEH_MASS = 0  # kg
VEH_RADIUS = 1  # m
VEH_CW_AREA = 2  # m²
VEH_RHO_AIR = 3  # kg/m³
VEH_R_WIDTH = 4

# -- spring-dampers: sd_i[s], sd_r[s] ----------------------------------------------------------
SD_A = 0  # shaft (-1: the housing)
SD_B = 1
SD_I_WIDTH = 2
SD_C = 0  # N·m/rad
SD_D = 1  # N·m·s/rad
SD_PHI_REL0 = 2  # rad
SD_R_WIDTH = 3

# -- pump: pump_i, pump_r ---------------------------------------------------------------------
PUMP_SHAFT = 0
PUMP_NODE = 1  # the line node it feeds
PUMP_I_WIDTH = 2
PUMP_TORQUE = 0  # N·m of drive per Pa: D/2π/η_hm
PUMP_DISPLACEMENT = 1  # m³/rad: D/2π
PUMP_LEAKAGE = 2  # m³/(s·Pa)
PUMP_SHARE = 3  # the share of its flow it delivers (the fault pump_delivery)
PUMP_K_DRAIN = 4  # m³/(s·Pa^0.5): the orifices from its node to the sump
PUMP_Q_DRAIN_MAX = 5  # m³/s drained at PUMP_P_MAX
PUMP_P_MAX = 6  # Pa, the most the line regulator asks for
PUMP_LEAK_REF = 7  # m³/(s·Pa), PUMP_LEAKAGE at the oil's reference temperature
PUMP_R_WIDTH = 8

# -- valve operations in causal order: ops_i[o], ops_r[o] -------------------------------------
OP_KIND = 0  # one of OP_*
OP_OUT = 1  # the node it sets
OP_SUPPLY = 2  # the node that supplies it (-1: none)
OP_PILOT = 3  # the node that pilots it (-1: none)
OP_I_WIDTH = 4
OP_REGULATOR = 0  # out = min(p0 + gain·p(pilot), p_max)
OP_REDUCING = 1  # out = min(set, p(supply))
OP_PILOTED = 2  # out = min(max(gain·p(pilot) + offset, 0), p(supply))
OP_EDS = 3  # out = min(max(its lagged set point, 0), p(supply))
OPR_P0 = 0  # Pa: a regulator's p0, a reducing valve's set pressure
OPR_SET = 0
OPR_GAIN = 1
OPR_P_MAX = 2  # Pa: a regulator's
OPR_OFFSET = 2  # Pa: a piloted valve's
OPR_EDS = 3  # an EDS operation's EDS (its row in eds_r)
OPR_K_SPILL = 4  # m³/(s·Pa^0.5): a regulator's spill edge fully open, Cd·A_max·sqrt(2/rho)
OPR_BAND = 5  # Pa: its proportional band
OP_R_WIDTH = 6

# -- EDS: eds_r[k] ----------------------------------------------------------------------------
EDS_RISING = 0  # 1.0: the pressure rises with the current
EDS_I_LOW = 1  # A, end of the dead band
EDS_I_HIGH = 2  # A, start of saturation
EDS_P_MAX = 3  # Pa
EDS_DECAY = 4  # exp(-h/tau) of the set point's lag over one step (tau times eds_lag)
EDS_STUCK = 5  # Pa, where a stuck spool holds (NaN: free)
EDS_WIDTH = 6

# -- cylinders: cyl_i[c], cyl_r[c] ------------------------------------------------------------
CYL_FEED = 0  # its fixed feed node (-1: routed by the shift valves)
CYL_CF_SHAFT = 1  # the shaft whose speed makes its centrifugal pressure (-1: none)
CYL_I_WIDTH = 2
CYL_AREA = 0  # m²
CYL_F0 = 1  # N, spring preload
CYL_K = 2  # N/m, spring rate
CYL_STROKE = 3  # m
CYL_K_PACK = 4  # N/m
CYL_LEAK = 5  # m³/(s·Pa), nominal and the fault leak's extra
CYL_K_FEED = 6  # orifice coefficient of its feed, m³/(s·Pa^0.5)
CYL_CF = 7  # Pa per (rad/s)²: its centrifugal pressure coefficient
CYL_K_EXHAUST = 8  # orifice coefficient of the exhaust it drains to when not routed
CYL_R_LAM = 9  # Pa·s/m³, its feed passage's laminar resistance at the oil's temperature now
CYL_LEAK_REF = 10  # m³/(s·Pa), the seals' nominal leakage at the reference temperature
CYL_LEAK_EXTRA = 11  # m³/(s·Pa), the fault leak's (kept as given)
CYL_R_PER_NU = 12  # Pa·s/m³ per m²/s: its passage's 128·rho·L/(pi·D⁴)
CYL_R_WIDTH = 13

# -- the oil: therm_r (hydraulics.circuit.Thermal, hydraulics.viscosity.Viscosity) -------------
THERM_ON = 0  # 1.0: the temperature is a state (the circuit has [thermal])
THERM_C = 1  # J/K
THERM_G = 2  # W/K, the cooler
THERM_COOLANT = 3  # °C
VISC_ON = 4  # 1.0: the viscosity follows the temperature (the oil has a viscosity curve)
VISC_A = 5  # Walther's constants
VISC_B = 6
VISC_NU_REF = 7  # mm²/s at the reference temperature
VISC_BAND = 8  # K: what depends on the temperature is set again when it moves by this
THERM_WIDTH = 9
CYLS_PREV = 0  # a cylinder's state besides its position: where it was two updates ago (m)
CYLS_IDLE = 1  # 1.0: at rest, exhausted, skipped (causal_kernel._cylinders)
CYLS_WIDTH = 2
STATUS_UNSETTLED = 0  # what a call of the kernel reports: steps whose mode iteration ran out,
STATUS_DIVERGED = 1  # and 1 when a speed or pressure is no longer finite at its end,
STATUS_FOREIGN = 2  # and 1 when its arrays are not of the structure it was compiled for
STATUS_WIDTH = 3
OIL_T = 0  # the oil state: its temperature (°C), and the one the parameters are set for
OIL_APPLIED = 1
OIL_WIDTH = 2

# -- routing: route[row, c], the channel node feeding cylinder c (-1: exhausted) -----------------
ROUTE_FIXED = ("P", "R", "N")  # rows 0, 1, 2 by selector; row 3 is unused (D)
SEL_D = 3  # the selector code of D: routed by the MV positions
ROUTE_BY_MVS = 4  # then one row per MV bit pattern (MV1 the leftmost bit)

# -- shift valves: mv_r[j] (parameters), mv_s[j] (state) ----------------------------------------
MV_ON_DELAY = 0  # s, pull-in dead time
MV_OFF_DELAY = 1  # s, drop-out dead time
MV_TRAVEL = 2  # s, full travel
MV_STUCK = 3  # where a stuck spool sits, 0..1 (NaN: free)
MV_R_WIDTH = 4
MVS_POSITION = 0  # 0..1
MVS_TARGET = 1  # 0/1: the solenoid's last command
MVS_START = 2  # s, when the travel towards it starts (after the dead time)
MVS_WIDTH = 3


# -- the arrays the kernel takes, as views into a few buffers (gbtest.plant.flat): the rows of
# its table, the state's (a plant's own), the mode operators' (shared), the packed model's ----
STATE_ARRAYS = ("w", "phi", "modes", "xcyl", "pcmd", "pnode", "pcyl", "mv_s", "oil", "cyl_s")
OPS_ARRAYS = ("A_all", "B_all", "P_all", "G_all")
KERNEL_ARRAYS = (
    "fint", "freal", "fmu", "eng_i", "eng_r", "eng_tab", "conv_i", "conv_tab", "veh_i",
    "veh_r", "sd_i", "sd_r", "pump_i", "pump_r", "ops_i", "ops_r", "eds_r", "cyl_i", "cyl_r",
    "route", "mv_r", "con_i", "con_r", "con_g", "drag_i", "drag_r", "therm_r", "gear_r",
)  # fmt: skip
# The gearbox's structure, compiled into the kernel (causal_specialise): its sizes, the loops'
# bounds, and the integer tables that no fault re-packs (causal_pack.REPACKED), as constants
SIZES = ("n", "nf", "ncyl", "nnode", "nmv", "ne", "nc")  # shafts, elements, cylinders, nodes,
# shift valves, EDS, constraints
FIXED_ARRAYS = (
    "eng_i", "conv_i", "veh_i", "sd_i", "pump_i", "ops_i", "cyl_i", "route", "con_i", "drag_i",
)  # fmt: skip
ROW_OPS = len(STATE_ARRAYS)  # the operators' first row in the table
ROW_MODEL = ROW_OPS + len(OPS_ARRAYS)  # the model's

# -- outputs, one row per output instant ---------------------------------------------------------
OUT_T = 0  # s; then the node pressures, the cylinders (p, x), the shafts (w, a), the MV
# positions, the friction elements (mode, tau), the constraint torques, the oil's
# temperature and gear/actual, in that order
OUT_CYL_P, OUT_CYL_X, OUT_CYL_WIDTH = 0, 1, 2
OUT_SHAFT_W, OUT_SHAFT_A, OUT_SHAFT_WIDTH = 0, 1, 2
OUT_ELEMENT_MODE, OUT_ELEMENT_TAU, OUT_ELEMENT_WIDTH = 0, 1, 2
# after the constraint torques: °C, and the code of the gear whose elements are all stuck
OUT_OIL, OUT_GEAR, OUT_TAIL_WIDTH = 0, 1, 2


@equation
def out_columns(
    nnode: int, ncyl: int, n: int, nmv: int, nf: int, nc: int
) -> tuple[int, int, int, int, int, int, int]:
    """Where each group of outputs starts (nodes, cylinders, shafts, MVs, elements,
    constraints; then the oil's temperature and the gear, L.OUT_OIL, L.OUT_GEAR past the
    constraint torques) and the width of a row."""
    nodes = OUT_T + 1
    cyl = nodes + nnode
    shafts = cyl + OUT_CYL_WIDTH * ncyl
    mvs = shafts + OUT_SHAFT_WIDTH * n
    elements = mvs + nmv
    constraints = elements + OUT_ELEMENT_WIDTH * nf
    return nodes, cyl, shafts, mvs, elements, constraints, constraints + nc + OUT_TAIL_WIDTH


# -- the parts of a step, as the profiled build of the kernel times them (causal_profile.py):
# each tick charges the time since the last to its part ---------------------------------------
PART_OIL = 0  # the oil temperature's parameters set again (when it has moved)
PART_VALVES = 1  # the line's flow balance, the EDS lags, valves and regulators
PART_ROUTING = 2  # the shift valves and the routing weights
PART_CYLINDERS = 3  # the pistons' point-implicit update and the seal flows
PART_NORMAL = 4  # the elements' normal forces and their mu's pressure factor
PART_LOADS = 5  # engine, converter, road load, spring-dampers, drags, pump torque
PART_ENGAGE = 6  # elements that engage or come free
PART_SLIP = 7  # the sliding elements' torques (film drag, mu tables)
PART_MESH = 8  # the meshes' losses
PART_SOLVE = 9  # the mode solve: accelerations from the torques
PART_STICK = 10  # the stick checks and the break-away of overloaded stuck elements
PART_STEP = 11  # the speeds' step, the projection, the oil's temperature, the angles
PART_RECORD = 12  # the output row
PART_NAMES = (
    "oil", "valves", "routing", "cylinders", "normal_forces", "loads", "engage",
    "slip_torques", "mesh_losses", "mode_solve", "stick_slip", "step", "record",
)  # fmt: skip
PART_LAST = len(PART_NAMES)  # the clock's last tick
PART_WIDTH = PART_LAST + 1
