"""The hydraulic circuit read from TOML: components, the nodes that join them, the routing.

Every component keeps its parameters (SI) and its own equations here (``@equation``: the
acausal formulation calls them in Python, the causal kernel compiled); how the components are
connected is each formulation's own (``acausal.py``, ``gbtest.plant.causal_kernel``).

Nodes are named by the component ports that meet at them; "tank" is the sump at 0 Pa gauge.
A node's volume is the sum of the port volumes of the components whose output lands on it; a
cylinder's chamber is a node of its own.
"""

from __future__ import annotations

import copy
import itertools
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

from gbtest.equations import equation
from gbtest.errors import InputError
from gbtest.hydraulics.oil import Oil
from gbtest.mechanics.network import Network
from gbtest.memo import Memo, depends_on, memo
from gbtest.parameters import Item, Override, Parameters, apply
from gbtest.paths import beside_or_reference, is_file, shown
from gbtest.schema import Checked, Doc, Field, check_fields, fail, label_of, read_toml

TANK = "tank"
SELECTORS = ("P", "R", "N", "D")
# the controller's files a circuit names in [circuit] (beside it, else in reference/)
CIRCUIT_FILES = {
    "calibration": ("egs/calibration.toml", "EGS calibration"),
    "actuators": ("egs/actuators.toml", "actuator signal table"),
}


# -- the components' equations (gbtest.equations: both formulations call these) ------------
@equation
def pump_flow(share: float, flow_per_rad: float, w: float) -> float:
    """Geometric flow (m³/s) of a pump turning at w (rad/s) that delivers this share of it."""
    return share * flow_per_rad * w


@equation
def laminar_leakage(leakage: float, ratio: float, extra: float) -> float:
    """A gap's leakage (m³/(s·Pa)) at a viscosity this ratio of the reference's: laminar, so
    inversely proportional to it; ``extra`` (a damaged seal's) is kept as given."""
    return leakage / ratio + extra


@equation
def pump_torque(torque_per_pa: float, p: float) -> float:
    """Drive torque (N·m) the pump takes at outlet pressure p (Pa)."""
    return torque_per_pa * p


@equation
def regulator_setpoint(p_pilot: float, p0: float, gain: float, p_max: float) -> float:
    """Spill regulator set point p0 + gain·p(pilot), at most p_max (Pa)."""
    return min(p0 + gain * p_pilot, p_max)


# Spool edges open smoothly (a hyperbola through the underlap) so that Newton iterations of
# the implicit solver do not straddle a kink where a valve holds its set point.
EDGE_SMOOTHING = 0.02


@equation
def spool_edge(u: float, eps: float) -> tuple[float, float]:
    """Opening 0..1 of a spool edge at overlap u (1 = fully open), and its slope: the
    hyperbola 0.5·(u + sqrt(u² + eps²)) through the underlap."""
    if u >= 1.0:
        return 1.0, 0.0
    r = math.sqrt(u * u + eps * eps)
    return 0.5 * (u + r), 0.5 * (1.0 + u / r)


@equation
def regulator_droop(
    p_set: float, q_pump: float, a: float, k_d: float, k_spill: float, band: float, eps: float
) -> float:
    """The pressure (Pa) at which a spill regulator set to p_set passes to the sump what its
    node does not take, in steady state: q_spill = q_pump − a·p − k_d·√p (m³/s; a conductance,
    an orifice coefficient). Its edge, half open at the set point and fully open a half band
    (Pa) above, opens to s = q_spill/(k_spill·√p) (k_spill = Cd·A_max·sqrt(2/rho)), which is
    overlap u = s − eps²/(4s) of ``spool_edge`` inverted, so p = p_set + (u − 0.5)·band: below
    the set point while the spill is small, above it while it is large (the droop of a
    proportional valve). Three fixed-point steps from p_set (each shrinks the error some
    fiftyfold); no lower than the edge's closing, p_set − band/2."""
    p_low = p_set - 0.5 * band
    p = p_set
    for _ in range(3):
        sp = math.sqrt(max(p, 1.0))
        q = q_pump - a * p - k_d * sp
        s = q / (k_spill * sp)
        if s >= 1.0:  # fully open: the orifice law alone
            return max(p_set + 0.5 * band, (q / k_spill) ** 2)
        s = max(s, 1e-9)
        p = max(p_set + (s - eps * eps / (4.0 * s) - 0.5) * band, p_low)
    return p


@equation
def piloted_setpoint(p_pilot: float, gain: float, offset: float) -> float:
    """Piloted reducing valve set point gain·p(pilot) + offset (Pa)."""
    return gain * p_pilot + offset


@equation
def eds_setpoint(i: float, i_low: float, i_high: float, p_max: float, rising: bool) -> float:
    """EDS set point (Pa) at current i (A): linear between the dead band's end i_low and
    saturation at i_high, rising or falling with the current."""
    frac = min(max((i - i_low) / (i_high - i_low), 0.0), 1.0)
    return p_max * (frac if rising else 1.0 - frac)


@equation
def centrifugal_pressure(coefficient: float, w: float) -> tuple[float, float]:
    """Centrifugal pressure of a rotating chamber, coefficient·ω² (Pa), and its slope by ω."""
    return coefficient * w * w, 2.0 * coefficient * w


@equation
def pack_force(x: float, stroke: float, k_pack: float) -> tuple[float, float]:
    """Pack force (N, the element's normal force) at piston position x (m) past the stroke,
    and its slope; the back stop, as stiff, below 0."""
    if x > stroke:
        return k_pack * (x - stroke), k_pack
    if x < 0.0:
        return k_pack * x, k_pack
    return 0.0, 0.0


@equation
def piston_load(
    x: float, preload: float, spring_rate: float, stroke: float, k_pack: float
) -> tuple[float, float]:
    """Return spring and pack against the piston at x (m): F0 + k·x + F_pack(x) (N), and
    its slope (N/m). The massless piston's force balance is A·(p + p_cf) = this load."""
    fp, kp = pack_force(x, stroke, k_pack)
    return preload + spring_rate * x + fp, spring_rate + kp


@dataclass
class Pump:
    name: str
    shaft: str
    out: str
    displacement: float  # m³/rev
    leakage: float  # m³/(s·Pa)
    efficiency_hm: float
    port_volume: float  # m³
    # plant fault pump_delivery: the share of its flow it delivers (wear, low oil level, air)
    delivery: float = 1.0
    viscosity_ratio: float = 1.0  # the oil's viscosity now over the reference's

    @property
    def gap_leakage(self) -> float:
        """Leakage now, m³/(s·Pa): laminar, inversely proportional to the viscosity."""
        return laminar_leakage(self.leakage, self.viscosity_ratio, 0.0)

    @property
    def flow_per_rad(self) -> float:
        """Geometric flow per shaft speed, m³/rad."""
        return self.displacement / (2.0 * math.pi)

    @property
    def torque_per_pa(self) -> float:
        """Drive torque per outlet pressure, N·m/Pa (D/2π/η, whatever share it delivers)."""
        return self.displacement / (2.0 * math.pi) / self.efficiency_hm


@dataclass
class Orifice:
    name: str
    a: str
    b: str
    diameter: float  # m


@dataclass
class Regulator:
    """Spill regulator holding ``node`` at p0 + gain·p(pilot), at most p_max."""

    name: str
    node: str
    pilot: str
    p0: float  # Pa
    gain: float
    p_max: float  # Pa
    band: float  # Pa
    area_max: float  # m²
    port_volume: float  # m³

    def setpoint(self, p_pilot: float) -> float:
        return regulator_setpoint(p_pilot, self.p0, self.gain, self.p_max)


@dataclass
class ReducingValve:
    """3-way reducing valve: out = set (or gain·p(pilot) + offset), fed from supply."""

    name: str
    supply: str
    out: str
    pilot: str | None
    set: float  # Pa, when there is no pilot
    gain: float
    offset: float  # Pa
    band: float  # Pa
    area_max: float  # m²
    port_volume: float  # m³

    def setpoint(self, p_pilot: float) -> float:
        return self.set if self.pilot is None else piloted_setpoint(p_pilot, self.gain, self.offset)


@dataclass
class Eds:
    """Electro-hydraulic pressure regulator: current (A) -> pilot pressure (Pa)."""

    name: str
    rising: bool
    supply: str
    out: str
    i_low: float  # A, end of the dead band
    i_high: float  # A, start of saturation
    p_max: float  # Pa
    tau: float  # s
    band: float  # Pa
    area_max: float  # m²
    port_volume: float  # m³
    # plant faults: eds_lag, a factor on tau; eds_stuck, the output pressure (Pa) at which
    # the spool sticks (NaN: free); eds_offset, a shift of the characteristic (A)
    lag_factor: float = 1.0
    stuck: float = math.nan
    current_offset: float = 0.0

    @property
    def lag(self) -> float:
        """The set point's lag time constant now, s."""
        return self.tau * self.lag_factor

    @property
    def current_band(self) -> tuple[float, float]:
        """The currents (A) between which the set point spans its range now: the nominal
        ones moved by the fault's offset."""
        return self.i_low + self.current_offset, self.i_high + self.current_offset

    def setpoint(self, i: float) -> float:
        i_low, i_high = self.current_band
        return eds_setpoint(i, i_low, i_high, self.p_max, self.rising)


@dataclass
class Mv:
    """On/off shift solenoid: dead time, then a linear travel of the valve."""

    name: str
    on_delay: float  # s
    off_delay: float  # s
    travel: float  # s
    stuck: float = math.nan  # plant fault mv_stuck: where the spool sits, 0..1 (NaN: free)


@dataclass
class Centrifugal:
    shaft: str
    r_outer: float  # m
    r_inner: float  # m
    enabled: bool

    def coefficient(self, density: float) -> float:
        """ρ·(r_o² − r_i²)/2, Pa/(rad/s)² (0 when disabled)."""
        return 0.5 * density * (self.r_outer**2 - self.r_inner**2) if self.enabled else 0.0

    def pressure(self, density: float, w: float) -> tuple[float, float]:
        """p_cf = ρ·ω²·(r_o² − r_i²)/2 (Pa) and its derivative by ω."""
        return centrifugal_pressure(self.coefficient(density), w)


@dataclass
class Cylinder:
    name: str
    element: str
    feed: str | None  # fixed supply node; None: routed by the shift valves
    area: float  # m²
    spring_preload: float  # N
    spring_rate: float  # N/m
    stroke: float  # m
    dead_volume: float  # m³
    feed_diameter: float  # m
    pack_stiffness: float  # N/m
    seal_damping: float  # N·s/m
    leakage: float  # m³/(s·Pa), at the oil's reference temperature
    centrifugal: Centrifugal | None = None
    # the laminar feed passage in series with the feed orifice (bores in the valve body and
    # the shaft): Hagen-Poiseuille, its resistance proportional to the viscosity; 0: none
    passage_length: float = 0.0  # m
    passage_diameter: float = 1.0  # m
    extra_leakage: float = 0.0  # plant fault leak: seal leakage besides the nominal, m³/(s·Pa)
    # at the oil's temperature now (gbtest.hydraulics.thermal.set_oil_temperature)
    viscosity_ratio: float = 1.0  # the oil's viscosity now over the reference's
    r_passage: float = 0.0  # Pa·s/m³, the feed passage's laminar resistance

    @property
    def node(self) -> str:
        return f"cyl/{self.name}"

    @property
    def seal_leakage(self) -> float:
        """Leakage to the sump now, nominal (laminar: by the viscosity) and the fault's extra
        (a damaged seal: kept as given), m³/(s·Pa)."""
        return laminar_leakage(self.leakage, self.viscosity_ratio, self.extra_leakage)

    def pack_force(self, x: float) -> tuple[float, float]:
        """Pack force (N, the element's normal force) and its slope; the back stop below 0."""
        return pack_force(x, self.stroke, self.pack_stiffness)

    def piston_load(self, x: float) -> tuple[float, float]:
        """Spring and pack force against the piston (N) at x, and its slope."""
        return piston_load(
            x, self.spring_preload, self.spring_rate, self.stroke, self.pack_stiffness
        )


@dataclass
class Thermal:
    """The oil's temperature as a state: C·dT/dt = P_heat − G·(T − T_coolant). P_heat is
    what the named parts of the drivetrain dissipate (slip, converter, meshes, drags) and
    the pump's drive power (it ends up as heat in the oil)."""

    heat_capacity: float  # J/K
    cooler_conductance: float  # W/K
    coolant_c: float  # °C
    heated_by: list[str]

    def rate(self, heat_w: float, temp_c: float) -> float:
        """dT/dt, K/s."""
        return thermal_rate(
            heat_w, temp_c, self.heat_capacity, self.cooler_conductance, self.coolant_c
        )


@equation
def thermal_rate(
    heat_w: float, temp_c: float, capacity: float, g_cool: float, t_cool: float
) -> float:
    """The sump's dT/dt (K/s): heat in, less what the cooler takes, over the heat capacity."""
    return (heat_w - g_cool * (temp_c - t_cool)) / capacity


@dataclass
class Routing:
    """Which channel node feeds which cylinder, by selector and (in D) by MV states."""

    mvs: list[str]
    exhaust_diameter: float  # m
    fixed: dict[str, dict[str, str]]  # selector P/R/N -> {cylinder: channel}
    by_mvs: dict[tuple[int, ...], dict[str, str]]  # D: MV bits -> {cylinder: channel}

    def table(self, selector: str, bits: tuple[int, ...]) -> dict[str, str]:
        """{cylinder: channel} with the lever here and the shift valves switched to these
        bits (they count only in a driving position: the manual valve feeds them there)."""
        return self.fixed[selector] if selector in self.fixed else self.by_mvs[bits]


@dataclass
class Circuit:
    file: str
    name: str
    mechanics: Path
    oil: Oil
    pumps: list[Pump]
    orifices: list[Orifice]
    regulators: list[Regulator]
    valves: list[ReducingValve]
    eds: list[Eds]
    mvs: list[Mv]
    routing: Routing
    cylinders: list[Cylinder]
    nodes: list[str] = field(default_factory=list)
    volumes: dict[str, float] = field(default_factory=dict)  # fixed node volumes, m³
    thermal: Thermal | None = None  # None: the oil stays at its initial temperature
    calibration: Path = Path()  # the EGS calibration for this gearbox
    actuators: Path = Path()  # the actuator signal table: EDS and MV <-> DBC signals

    def cylinder(self, name: str) -> Cylinder:
        return next(c for c in self.cylinders if c.name == name)


def _num(kind: str = "positive", doc: str = "", default: float | None = None) -> Field:
    return Field(kind, default is None, default, doc)


SCHEMAS: dict[str, dict[str, Field]] = {
    "pump": {
        "name": Field("name"),
        "shaft": Field("str"),
        "out": Field("str"),
        "displacement": _num(doc="m³/rev"),
        "leakage": _num("nonneg", "m³/(s·Pa)"),
        "efficiency_hm": _num(doc="hydro-mechanical efficiency", default=1.0),
        "port_volume": _num(doc="m³"),
    },
    "orifice": {
        "name": Field("name"),
        "a": Field("str"),
        "b": Field("str"),
        "diameter": _num(doc="m"),
    },
    "regulator": {
        "name": Field("name"),
        "node": Field("str"),
        "pilot": Field("str"),
        "p0": _num("nonneg", "Pa"),
        "gain": _num("nonneg"),
        "p_max": _num(doc="Pa"),
        "band": _num(doc="Pa"),
        "area_max": _num(doc="m²"),
        "port_volume": _num(doc="m³"),
    },
    "reducing_valve": {
        "name": Field("name"),
        "supply": Field("str"),
        "out": Field("str"),
        "pilot": Field("str", False, None, "pilot node; without it the set pressure is fixed"),
        "set": _num("nonneg", "Pa, fixed set pressure", default=0.0),
        "gain": _num("nonneg", default=1.0),
        "offset": _num("number", "Pa", default=0.0),
        "band": _num(doc="Pa"),
        "area_max": _num(doc="m²"),
        "port_volume": _num(doc="m³"),
    },
    "eds": {
        "name": Field("name"),
        "characteristic": Field("str", doc="rising or falling"),
        "supply": Field("str"),
        "out": Field("str"),
        "i_low": _num("nonneg", "A"),
        "i_high": _num(doc="A"),
        "p_max": _num(doc="Pa"),
        "tau": _num(doc="s"),
        "band": _num(doc="Pa"),
        "area_max": _num(doc="m²"),
        "port_volume": _num(doc="m³"),
    },
    "mv": {
        "name": Field("name"),
        "on_delay": _num("nonneg", "s"),
        "off_delay": _num("nonneg", "s"),
        "travel": _num(doc="s"),
    },
    "cylinder": {
        "name": Field("name"),
        "element": Field("str", doc="the friction element it applies"),
        "feed": Field("str", False, None, "fixed supply node (otherwise routed)"),
        "area": _num(doc="m²"),
        "spring_preload": _num("nonneg", "N"),
        "spring_rate": _num("nonneg", "N/m"),
        "stroke": _num(doc="m"),
        "dead_volume": _num(doc="m³"),
        "feed_diameter": _num(doc="m"),
        "pack_stiffness": _num(doc="N/m"),
        "seal_damping": _num(doc="N·s/m"),
        "leakage": _num("nonneg", "m³/(s·Pa) at the oil's reference temperature"),
        "passage_length": _num("nonneg", "m, the laminar feed passage", 0.0),
        "passage_diameter": _num(doc="m", default=1.0),
        "centrifugal": Field("table_of", False, None, "{shaft, r_outer, r_inner, enabled}"),
    },
}
OIL_FIELDS = {
    "density": _num(doc="kg/m³"),
    "bulk_modulus": _num(doc="Pa"),
    "air_fraction": _num("nonneg"),
    "polytropic_index": _num(),
    "p_laminar": _num(doc="Pa"),
    "discharge_coefficient": _num(),
    "viscosity": Field("table", False, None, "[[°C, mm²/s], [°C, mm²/s]]: two points"),
    "reference_c": Field("number", False, 80.0, "°C the leakages, passages and drags hold at"),
}
THERMAL_FIELDS = {
    "heat_capacity": _num(doc="J/K: the sump's oil and the case around it"),
    "cooler_conductance": _num("nonneg", "W/K from the oil to the coolant"),
    "coolant_c": Field("number", doc="°C, the coolant behind the oil cooler"),
    "heated_by": Field("names", doc="the friction elements, loads and gear sets in the oil"),
}
CENTRIFUGAL_FIELDS = {
    "shaft": Field("str"),
    "r_outer": _num(doc="m"),
    "r_inner": _num("nonneg", "m"),
    "enabled": Field("bool", False, True),
}
# what a scenario's [parameters] may set: a field of a component or of a single table
_FIELDS: dict[str, dict[str, Field]] = {**SCHEMAS, "oil": OIL_FIELDS, "thermal": THERMAL_FIELDS}


def _items(data: Doc, kind: str, file: str) -> list[Checked]:
    arr = data.get(kind, [])
    if not isinstance(arr, list) or not all(isinstance(x, dict) for x in arr):
        raise fail(file, kind, f"expected an array of tables [[{kind}]]")
    fields = dict(SCHEMAS[kind])
    out = []
    for i, spec in enumerate(arr):
        label = label_of(kind, spec, i)
        sub = {k: v for k, v in spec.items() if k != "centrifugal"}
        checked = check_fields(
            file, label, sub, {k: f for k, f in fields.items() if k != "centrifugal"}
        )
        if kind == "cylinder":
            cf = spec.get("centrifugal")
            if cf is not None:
                if not isinstance(cf, dict):
                    raise fail(file, f"{label}.centrifugal", "expected a table")
                c = check_fields(file, f"{label}.centrifugal", cf, CENTRIFUGAL_FIELDS)
                if not c["r_outer"] > c["r_inner"]:
                    raise fail(file, f"{label}.centrifugal", "r_outer must exceed r_inner")
                checked["centrifugal"] = Centrifugal(**c)
            else:
                checked["centrifugal"] = None
        out.append(checked)
    return out


def _routing(data: object, file: str, mv_names: list[str]) -> Routing:
    if not isinstance(data, dict):
        raise fail(file, "routing", "missing the [routing] table")
    mvs = data.get("mvs")
    if not isinstance(mvs, list) or any(m not in mv_names for m in mvs):
        raise fail(file, "routing.mvs", f"expected a list of MV names from {mv_names}")
    ex = data.get("exhaust_diameter")
    if isinstance(ex, bool) or not isinstance(ex, int | float) or ex <= 0:
        raise fail(file, "routing.exhaust_diameter", "expected a diameter > 0 m")
    fixed: dict[str, dict[str, str]] = {}
    for sel in ("P", "R", "N"):
        tab = data.get(sel)
        if not isinstance(tab, dict):
            raise fail(file, f"routing.{sel}", "expected {cylinder = channel, ...}")
        fixed[sel] = tab
    d = data.get("D")
    if not isinstance(d, dict):
        raise fail(file, "routing.D", "expected a table of MV states")
    by: dict[tuple[int, ...], dict[str, str]] = {}
    for bits in itertools.product((0, 1), repeat=len(mvs)):
        key = "".join(map(str, bits))
        tab = d.get(key)
        if not isinstance(tab, dict):
            raise fail(file, f"routing.D.{key}", "every MV state needs a routing table")
        by[bits] = tab
    extra = set(data) - {"mvs", "exhaust_diameter", "P", "R", "N", "D"}
    if extra:
        raise fail(file, f"routing.{sorted(extra)[0]}", "unknown field")
    return Routing(mvs, float(ex), fixed, by)


# circuits as loaded: each load hands out a copy (a run sets its components' faults and
# the oil's temperature)
_CIRCUITS: Memo[Circuit] = memo("circuit")


def load_circuit(path: str | Path, parameters: Parameters | None = None) -> Circuit:
    """Read and validate a circuit file; refuse it with one line naming the component.
    ``parameters``: fields of its components a scenario sets (the ``circuit.`` paths of
    its ``[parameters]``, ``gbtest.parameters``). Loaded once per content
    (``gbtest.memo``): each call gets its own copy."""
    path = Path(path)
    file = str(shown(path))
    if not is_file(path):
        raise InputError(file, "", "no such circuit file")
    # where the files it names are found: beside it, else in reference/ (which the working
    # folder and $GBTEST_REFERENCE choose)
    where = (str(Path.cwd()), os.environ.get("GBTEST_REFERENCE"))
    params = (parameters or Parameters()).of("circuit")
    key = (str(path.resolve()), file, where, Parameters(params).key("circuit"))
    return copy.deepcopy(_CIRCUITS.get(key, lambda: _load(path, file, params)))


def _load(path: Path, file: str, params: tuple[Override, ...] = ()) -> Circuit:
    depends_on(path)
    data = read_toml(path, None)
    if params:
        data = _with(data, params, file)
    known = {"circuit", "oil", "thermal", "routing", *SCHEMAS}
    for key in data:
        if key not in known:
            raise fail(
                file, key, f"unknown component type; expected one of {', '.join(sorted(known))}"
            )
    meta = data.get("circuit", {})
    if not isinstance(meta, dict) or not isinstance(meta.get("mechanics"), str):
        raise fail(
            file, "circuit.mechanics", "expected the drivetrain network file (in reference/)"
        )
    unknown = set(meta) - set(CIRCUIT_FILES) - {"name", "mechanics"}
    if unknown:
        raise fail(file, f"circuit.{sorted(unknown)[0]}", "unknown field")
    named: dict[str, Path] = {}
    for key, (default, what) in {"mechanics": ("", "network"), **CIRCUIT_FILES}.items():
        rel = meta.get(key, default)
        if not isinstance(rel, str):
            raise fail(file, f"circuit.{key}", f"expected the {what} file (a path)")
        depends_on(path.parent / rel)  # whether it lies beside the circuit
        named[key] = beside_or_reference(path, rel)
        depends_on(named[key])
        if not is_file(named[key]):
            raise fail(file, f"circuit.{key}", f"no {what} file {rel!r}")
    mechanics = named["mechanics"]
    oil_raw = data.get("oil")
    if not isinstance(oil_raw, dict):
        raise fail(file, "oil", "missing the [oil] table")
    oil_spec = check_fields(file, "oil", oil_raw, OIL_FIELDS)
    visc = oil_spec.pop("viscosity")
    if visc is not None:
        pts = [(float(a), float(b)) for a, b in visc]
        if len(pts) != 2 or pts[0][0] >= pts[1][0] or not pts[0][1] > pts[1][1] > 0.0:
            raise fail(file, "oil.viscosity", "expected two points [[°C, mm²/s], [°C, "
                       "mm²/s]] at rising temperatures, the viscosity falling and > 0")  # fmt: skip
        oil_spec["viscosity"] = (pts[0], pts[1])
    oil = Oil(**oil_spec)
    thermal = None
    if "thermal" in data:
        if not isinstance(data["thermal"], dict):
            raise fail(file, "thermal", "expected a table")
        thermal = Thermal(**check_fields(file, "thermal", data["thermal"], THERMAL_FIELDS))

    pumps = [Pump(**s) for s in _items(data, "pump", file)]
    orifices = [Orifice(**s) for s in _items(data, "orifice", file)]
    regulators = [Regulator(**s) for s in _items(data, "regulator", file)]
    valves = [ReducingValve(**s) for s in _items(data, "reducing_valve", file)]
    eds = []
    for s in _items(data, "eds", file):
        ch = s.pop("characteristic")
        if ch not in ("rising", "falling"):
            raise fail(file, f"eds {s['name']!r}.characteristic", "expected rising or falling")
        if not s["i_high"] > s["i_low"]:
            raise fail(file, f"eds {s['name']!r}", "i_high must exceed i_low")
        eds.append(Eds(rising=ch == "rising", **s))
    mvs = [Mv(**s) for s in _items(data, "mv", file)]
    cylinders = [Cylinder(**s) for s in _items(data, "cylinder", file)]
    routing = _routing(data.get("routing"), file, [m.name for m in mvs])

    names: set[str] = set()
    all_names = [c.name for group in (pumps, orifices, regulators, valves, eds, mvs) for c in group]
    for name in [*all_names, *(c.name for c in cylinders)]:
        if name in names:
            raise fail(file, name, "duplicate component name")
        names.add(name)

    # A node's volume: the output ports that land on it.
    ports = [(p.out, p.port_volume) for p in pumps] + [(r.node, r.port_volume) for r in regulators]
    ports += [(v.out, v.port_volume) for v in valves] + [(e.out, e.port_volume) for e in eds]
    volumes: dict[str, float] = {}
    for node, vol in ports:
        volumes[node] = volumes.get(node, 0.0) + vol
    circuit = Circuit(
        file,
        str(meta.get("name", "")),
        mechanics,
        oil,
        pumps,
        orifices,
        regulators,
        valves,
        eds,
        mvs,
        routing,
        cylinders,
    )
    cyl_names = {c.name for c in cylinders}
    for sel, tab in [
        *routing.fixed.items(),
        *(("D " + str(k), v) for k, v in routing.by_mvs.items()),
    ]:
        for cyl, ch in tab.items():
            if cyl not in cyl_names:
                raise fail(file, f"routing.{sel}", f"unknown cylinder {cyl!r}")
            if ch not in volumes:
                raise fail(file, f"routing.{sel}.{cyl}", f"channel {ch!r} is no valve output")
    # Only an orifice may end on the sump; no output may be the sump or a cylinder chamber.
    for where, node in [
        *((f"pump {p.name!r}.out", p.out) for p in pumps),
        *((f"regulator {r.name!r}.node", r.node) for r in regulators),
        *((f"reducing_valve {v.name!r}.out", v.out) for v in valves),
        *((f"eds {e.name!r}.out", e.out) for e in eds),
    ]:
        if node == TANK or node.startswith("cyl/"):
            raise fail(file, where, f"{node!r} cannot be an output node")
    if len(set(routing.mvs)) != len(routing.mvs):
        raise fail(file, "routing.mvs", "an MV is listed twice")
    elements = [c.element for c in cylinders]
    for c in cylinders:
        if elements.count(c.element) > 1:
            raise fail(file, f"cylinder {c.name!r}.element", f"{c.element!r} has two cylinders")
    routed = {cyl for tab in [*routing.fixed.values(), *routing.by_mvs.values()] for cyl in tab}
    for c in cylinders:
        if c.feed and c.name in routed:
            raise fail(file, f"cylinder {c.name!r}.feed", "a fed cylinder cannot also be routed")
    refs = [(f"orifice {o.name!r}", n) for o in orifices for n in (o.a, o.b)]
    refs += [(f"regulator {r.name!r}", r.pilot) for r in regulators]
    refs += [(f"reducing_valve {v.name!r}", n) for v in valves for n in (v.supply, v.pilot) if n]
    refs += [(f"eds {e.name!r}", e.supply) for e in eds]
    refs += [(f"cylinder {c.name!r}", c.feed) for c in cylinders if c.feed]
    for where, node in refs:
        if node == TANK and not where.startswith("orifice"):
            raise fail(file, where, "only an orifice may draw on or drain to the tank")
        if node != TANK and node not in volumes:
            raise fail(
                file, where, f"node {node!r} has no volume: no pump or valve output lands on it"
            )
    circuit.volumes = volumes
    circuit.thermal = thermal
    circuit.calibration, circuit.actuators = named["calibration"], named["actuators"]
    circuit.nodes = [*volumes, *(c.node for c in cylinders)]
    return circuit


def circuit_fields(kind: str) -> dict[str, Field] | None:
    """The fields of a component type or single table of a circuit file (None: no such)."""
    return _FIELDS.get(kind)


def circuit_tables(data: Doc) -> list[Item]:
    """What a scenario's parameters may set in a circuit file's document: its single tables
    ([oil], [thermal]) and each component of its arrays of tables, as they are written."""
    tables: list[Item] = []
    for kind in ("oil", "thermal"):
        table = data.get(kind)
        if isinstance(table, dict):
            tables.append((kind, None, table))
    for kind in SCHEMAS:
        arr = data.get(kind, [])
        if isinstance(arr, list) and all(isinstance(c, dict) for c in arr):
            tables += [(kind, str(c.get("name", "")), c) for c in arr if isinstance(c, dict)]
    return tables


def _with(data: Doc, params: tuple[Override, ...], file: str) -> Doc:
    """The file's document with the scenario's overrides in."""
    done = apply(params, circuit_tables(data), circuit_fields, f"the circuit {file}")
    out = dict(data)
    for kind, _, spec in done:
        if kind in ("oil", "thermal"):
            out[kind] = spec
    for kind in SCHEMAS:
        specs = [spec for k, _, spec in done if k == kind]
        if specs:
            out[kind] = specs
    return out


def check_against(circuit: Circuit, net: Network) -> None:
    """The shafts and friction elements the circuit names must exist in its drivetrain."""
    file = circuit.file
    if circuit.thermal is not None:
        parts = {e.name for e in net.friction} | {c.name for c in net.constraints}
        parts |= {ld.name for ld in net.loads}
        for name in circuit.thermal.heated_by:
            if name not in parts:
                raise fail(file, "thermal.heated_by", f"no friction element, load or gear set "
                           f"{name!r} in {net.file}")  # fmt: skip
    for p in circuit.pumps:
        if p.shaft not in net.index:
            raise fail(file, f"pump {p.name!r}.shaft", f"no shaft {p.shaft!r} in {net.file}")
    names = {e.name for e in net.friction}
    for c in circuit.cylinders:
        if c.element not in names:
            raise fail(
                file,
                f"cylinder {c.name!r}.element",
                f"no friction element {c.element!r} in {net.file}",
            )
        if c.centrifugal and c.centrifugal.shaft not in net.index:
            raise fail(
                file,
                f"cylinder {c.name!r}.centrifugal.shaft",
                f"no shaft {c.centrifugal.shaft!r} in {net.file}",
            )
