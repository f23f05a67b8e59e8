"""The scenario model: which plant, which inputs over time, what must happen (the types a
scenario file is parsed into, and the names it uses)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from gbtest.faults.catalogue import FaultInstance
from gbtest.mechanics.friction import MODE_NAMES
from gbtest.mechanics.initial import InitialState
from gbtest.parameters import Parameters
from gbtest.plant.models import MODELS as PLANT_MODELS
from gbtest.scenario.ids import run_id
from gbtest.scenario.sweep import Swept
from gbtest.schema import Doc
from gbtest.signals import Signal

MODELS = (*PLANT_MODELS, "drivetrain")
CONTROLLERS = ("none", "virtual", "hardware")
# what the driver and the road do in closed loop
DRIVER_INPUTS = ("pedal", "brake", "road/grade", "road/friction", "selector")
MANUAL_GEAR = "lever/manual_gear"  # the gear asked for in the manual gate (0: not in it)
PLANT_OPTIONS = {"step": "causal", "method": "acausal", "rtol": "acausal", "atol": "acausal"}
DEFAULT_CIRCUIT = "hydraulics/zf5hp24.toml"
# A trace holds about 90 signals of 8 bytes per sample (the reference gearbox in closed loop:
# 696 B) [E]; a run is refused when its trace would pass MAX_TRACE_BYTES (about 1.7 h at 1 ms)
TRACE_BYTES_PER_SAMPLE = 700
MAX_TRACE_BYTES = 4 * 2**30
MODE_BY_NAME = {v: k for k, v in MODE_NAMES.items()}
NAMED_GEARS = ("R", "N")  # besides the forward gears, numbered 1, 2, ...


def is_gear(name: str) -> bool:
    """A gear's name as a gearbox's shift table gives it: R, N or a forward gear's number."""
    return name in NAMED_GEARS or (name.isdigit() and int(name) >= 1)


def manual_gate(position: str) -> int:
    """The gear a lever position in the manual gate asks for (``M3``: 3), 0 for any other."""
    gear = position[1:]
    return int(gear) if position.startswith("M") and gear.isdigit() and int(gear) >= 1 else 0


@dataclass
class EventExpectation:
    """Element ``element`` enters mode ``to`` at some instant in [after, before]."""

    element: str
    to: str
    after: float
    before: float
    id: str | None = None  # the requirement it checks, "REQ-..."


@dataclass
class LimitExpectation:
    """Signal ``signal`` stays within [min, max] over [after, before]."""

    signal: str
    min: float | None
    max: float | None
    after: float
    before: float
    unit: str = ""  # as the scenario wrote the bounds: "bar", or "" for SI
    scale: float = 1.0  # SI per that unit
    id: str | None = None


@dataclass
class ShiftExpectation:
    """Every shift ``frm`` -> ``to`` takes between min_s and max_s, from the command (the
    controller's target gear; open loop: the old gear letting go) to synchronisation."""

    frm: str
    to: str
    min_s: float
    max_s: float
    id: str | None = None


@dataclass
class WindowMax:
    """A score stays at most ``max`` over [after, before]."""

    max: float
    after: float
    before: float
    id: str | None = None


@dataclass
class LoadEffectExpectation:
    """A pressure sags below its set point while an element fills, at least this deep: the
    load effect of the shared supply (gbtest/scoring/load_effect.py), in a fill that begins
    within [after, before]."""

    filling: str  # the cylinder whose fill draws the supply down
    signal: str  # the pressure that sags, p/A
    min_depth: float  # Pa
    after: float
    before: float
    id: str | None = None


@dataclass
class EmergencyExpectation:
    """The emergency program: never (``never``), or entered in [after, after + within],
    optionally with a fault code."""

    never: bool = False
    after: float = 0.0
    within: float = 0.0
    fault_code: int | None = None
    id: str | None = None


@dataclass
class Expectations:
    gear_sequence: list[str] | None = None
    events: list[EventExpectation] = field(default_factory=list)
    limits: list[LimitExpectation] = field(default_factory=list)
    shifts: list[ShiftExpectation] = field(default_factory=list)
    max_jerk: WindowMax | None = None  # m/s³
    emergency: EmergencyExpectation | None = None
    no_shift_in_emergency: bool = False
    no_tie_up: bool = False
    # every shift within the limits of its type (reference/scoring.toml [shift_limits])
    shift_limits: bool = False
    load_effects: list[LoadEffectExpectation] = field(default_factory=list)
    # the requirement ids of the expectations that are no table ([expect.ids]): gear_sequence,
    # no_tie_up, no_shift_in_emergency, shift_limits, and max_jerk or emergency given as a
    # number or false (as tables, they take ``id`` like the [[expect.*]] tables)
    ids: dict[str, str] = field(default_factory=dict)


@dataclass
class Scenario:
    file: str
    name: str
    description: str
    tags: list[str]
    model: str
    network: Path  # the drivetrain network (model "drivetrain") or the hydraulic circuit
    duration: float  # s
    inputs: dict[str, Signal]
    expect: Expectations
    xfail: str | None = None  # why this scenario is expected to fail
    plant: dict[str, float | str] = field(default_factory=dict)  # solver / step options
    controller: str = "none"  # none: inputs drive the actuators; virtual: gbtest's EGS over CAN
    calibration: Doc = field(default_factory=dict)  # EGS calibration overrides
    faults: list[FaultInstance] = field(default_factory=list)
    seed: int = 0
    bus: str | None = None  # INTERFACE:CHANNEL for a hardware controller
    oil_temp_c: float = 80.0  # °C: the plant's oil at the start (its sensor reads the plant's)
    initial: InitialState | None = None  # a rolling start: speed and gear (None: at rest)
    vehicle: dict[str, float] = field(default_factory=dict)  # overrides of the network's
    # the fields of the circuit and network files it sets: [vehicle] and [parameters]
    parameters: Parameters = field(default_factory=Parameters)
    variant: dict[str, Swept] = field(default_factory=dict)  # swept values of this variant
    doc_sha256: str = ""  # of the scenario document as parsed (the variant's, for a sweep)

    def run_id(
        self, seed: int | None = None, model: str | None = None, controller: str | None = None
    ) -> str:
        """A stable id of this run from its inputs: the scenario document, the seed, the plant
        model and controller it ran with, the gbtest version, and the reference parameters,
        the fault catalogue and gbtest's source (``gbtest.scenario.ids``). Same inputs, same
        id."""
        used = self.seed if seed is None else seed
        return run_id(self.doc_sha256, used, model or self.model, controller or self.controller)
