"""The element registry: every element type a network file may hold (``[[shaft]]``,
``[[clutch]]``, ``[[planetary]]``, ..., and the powertrain components that register themselves:
engine, converter, road load), with its field schema and its builder."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from gbtest.mechanics.friction import HOUSING, FrictionElement, MuTable
from gbtest.mechanics.loads import Drag, QuadraticSpeedTorque, SpringDamper, TorqueSource
from gbtest.mechanics.network import Constraint, Load, Shaft
from gbtest.schema import Checked, Field, fail
from gbtest.signals import InputRef, Signal

HOUSING_NAME = "housing"


@dataclass
class BuildContext:
    """What a component builder sees: shaft lookup, the file, and the signal registry."""

    file: str
    index: dict[str, int]
    signals: list[Signal] = field(default_factory=list)
    inputs: dict[str, list[InputRef]] = field(default_factory=dict)
    added_inertia: dict[int, float] = field(default_factory=dict)

    def shaft(self, name: str) -> int:
        return HOUSING if name == HOUSING_NAME else self.index[name]

    def add_inertia(self, shaft: int, J: float) -> None:
        """A component that carries inertia of its own (a vehicle's mass) adds it to a shaft."""
        self.added_inertia[shaft] = self.added_inertia.get(shaft, 0.0) + J

    def input(self, name: str, default: float) -> InputRef:
        ref = InputRef(name, default)
        self.signals.append(ref)
        self.inputs.setdefault(name, []).append(ref)
        return ref


Element = Constraint | Load | FrictionElement
# a shaft's builder makes the Shaft and a joint's nothing: the loader merges those itself
Builder = Callable[[Checked, BuildContext], Element | list[Element] | Shaft | None]


@dataclass
class ElementType:
    fields: dict[str, Field]
    build: Builder
    doc: str = ""


FRICTION_FIELDS = {
    "fn_max": Field("positive", doc="maximum normal force, N"),
    "cgeo": Field("positive", False, 1.0, "geometry constant: faces x mean radius, m"),
    "peak": Field("number", False, 1.0, "static/kinetic friction ratio at zero slip (>= 1)"),
    "mu": Field("table", False, [[0.0, 0.5]], "[[slip rad/s, mu], ...] for slip >= 0"),
    "f_normalized": Field("signal", False, 0.0, "normal force / fn_max, 0..1"),
    "drag": Field("nonneg", False, 0.0, "oil-film drag while it slips, N·m·s/rad of slip"),
    "drag_max": Field("positive", False, 1.0, "the drag levels off towards this, N·m"),
    "mu_temperature": Field(
        "table", False, [[80.0, 1.0]], "[[oil °C, factor on mu], ...], held at its ends"
    ),
    "mu_pressure": Field(
        "table", False, [[0.0, 1.0]], "[[fn / fn_max, factor on mu], ...], held at its ends"
    ),
}


def _friction(kind: str) -> Builder:
    """Builder of a clutch, brake (flange a = housing) or one-way clutch."""

    def build(spec: Checked, ctx: BuildContext) -> FrictionElement:
        pts = spec["mu"]
        return FrictionElement(
            spec["name"],
            kind,
            HOUSING if kind == "brake" else ctx.shaft(spec["a"]),
            ctx.shaft(spec["shaft" if kind == "brake" else "b"]),
            spec["fn_max"],
            spec["cgeo"],
            spec["peak"],
            MuTable([p[0] for p in pts], [p[1] for p in pts]),
            spec["f_normalized"],
            freewheel=spec.get("freewheel"),
            drag=spec["drag"],
            drag_max=spec["drag_max"],
            mu_temperature=_factor_table(spec, ctx, kind, "mu_temperature"),
            mu_pressure=_factor_table(spec, ctx, kind, "mu_pressure"),
        )

    return build


def _factor_table(spec: Checked, ctx: BuildContext, kind: str, key: str) -> MuTable:
    pts = spec[key]
    if any(p[1] <= 0.0 for p in pts):
        raise fail(ctx.file, f"{kind} {spec['name']!r}.{key}", "expected factors > 0")
    return MuTable([p[0] for p in pts], [p[1] for p in pts])


def _build_gear(spec: Checked, ctx: BuildContext) -> Constraint:
    # w_a = ratio * w_b
    if spec["ratio"] == 0.0:
        raise fail(ctx.file, f"gear {spec['name']!r}.ratio", "expected a ratio w_a / w_b other "
                   "than 0 (a negative one turns the direction round)")  # fmt: skip
    return Constraint(
        spec["name"],
        {ctx.shaft(spec["a"]): 1.0, ctx.shaft(spec["b"]): -spec["ratio"]},
        HOUSING,
        _loss(spec, ctx, "gear"),
    )


def _loss(spec: Checked, ctx: BuildContext, kind: str) -> float:
    eta = float(spec["efficiency"])
    if not 0.5 <= eta <= 1.0:
        raise fail(
            ctx.file, f"{kind} {spec['name']!r}.efficiency",
            f"expected a mesh efficiency from 0.5 to 1 (1: ideal), got {eta:g}",
        )  # fmt: skip
    return 1.0 - eta


def _build_planetary(spec: Checked, ctx: BuildContext) -> Constraint:
    # Willis: w_sun + k*w_ring - (1+k)*w_carrier = 0
    k = spec["ratio"]
    coefs: dict[int, float] = {}
    for member, c in (("sun", 1.0), ("ring", k), ("carrier", -(1.0 + k))):
        i = ctx.shaft(spec[member])
        coefs[i] = coefs.get(i, 0.0) + c
    return Constraint(
        spec["name"], coefs, ctx.shaft(spec["carrier"]), _loss(spec, ctx, "planetary")
    )


ELEMENT_TYPES: dict[str, ElementType] = {
    "shaft": ElementType(
        {
            "name": Field("name"),
            "J": Field("nonneg", doc="inertia, kg·m²"),
            "w0": Field("number", False, 0.0, "initial speed, rad/s"),
            "phi0": Field("number", False, 0.0, "initial angle, rad"),
            "estimate": Field("bool", False, False, "the value is an engineering estimate"),
        },
        lambda s, c: Shaft(s["name"], s["J"], s["w0"], s["phi0"]),
        "a rigid rotating member with inertia",
    ),
    "joint": ElementType(
        {"a": Field("shaft"), "b": Field("shaft")},
        lambda s, c: None,
        "a rigid connection: a and b become one shaft",
    ),
    "gear": ElementType(
        {
            "name": Field("name"),
            "a": Field("shaft"),
            "b": Field("shaft"),
            "ratio": Field("number", doc="w_a / w_b"),
            "efficiency": Field("number", False, 1.0, "of the mesh, whichever way power flows"),
        },
        _build_gear,
        "an ideal gear, w_a = ratio * w_b",
    ),
    "planetary": ElementType(
        {
            "name": Field("name"),
            "sun": Field("shaft_or_housing"),
            "carrier": Field("shaft_or_housing"),
            "ring": Field("shaft_or_housing"),
            "ratio": Field("number", doc="ring teeth / sun teeth (> 1)"),
            "efficiency": Field(
                "number", False, 1.0, "of its meshes in the carrier's frame (basic efficiency)"
            ),
        },
        _build_planetary,
        "a simple planetary set (Willis equation)",
    ),
    "spring_damper": ElementType(
        {
            "name": Field("name"),
            "a": Field("shaft_or_housing"),
            "b": Field("shaft"),
            "c": Field("nonneg", doc="stiffness, N·m/rad"),
            "d": Field("nonneg", False, 0.0, "damping, N·m·s/rad"),
            "phi_rel0": Field("number", False, 0.0, "unstretched relative angle, rad"),
            "estimate": Field("bool", False, False, "the values are engineering estimates"),
        },
        lambda s, c: SpringDamper(
            s["name"], c.shaft(s["a"]), c.shaft(s["b"]), s["c"], s["d"], s["phi_rel0"]
        ),
        "a torsional spring and damper in parallel",
    ),
    "torque": ElementType(
        {"name": Field("name"), "shaft": Field("shaft"), "tau": Field("signal", doc="N·m")},
        lambda s, c: TorqueSource(s["name"], c.shaft(s["shaft"]), s["tau"]),
        "a torque source tau(t) accelerating the shaft",
    ),
    "quadratic_torque": ElementType(
        {
            "name": Field("name"),
            "shaft": Field("shaft"),
            "tau_nominal": Field("number", doc="torque at w_nominal, N·m"),
            "w_nominal": Field("positive", doc="rad/s"),
            "both_directions": Field("bool", False, False, "sign follows the speed"),
        },
        lambda s, c: QuadraticSpeedTorque(
            s["name"], c.shaft(s["shaft"]), s["tau_nominal"], s["w_nominal"], s["both_directions"]
        ),
        "a speed-dependent torque tau_nominal * (w/w_nominal)^2",
    ),
    "drag": ElementType(
        {
            "name": Field("name"),
            "shaft": Field("shaft"),
            "d1": Field("nonneg", False, 0.0, "viscous drag, N·m·s/rad"),
            "d2": Field("nonneg", False, 0.0, "quadratic (churning) drag, N·m·s²/rad²"),
            "estimate": Field("bool", False, False, "the values are engineering estimates"),
        },
        lambda s, c: Drag(s["name"], c.shaft(s["shaft"]), s["d1"], s["d2"]),
        "bearing, seal and churning drag of a shaft: -(d1·w + d2·w·|w|)",
    ),
    "clutch": ElementType(
        {"name": Field("name"), "a": Field("shaft"), "b": Field("shaft"), **FRICTION_FIELDS},
        _friction("clutch"),
        "a friction clutch between shafts a and b",
    ),
    "brake": ElementType(
        {"name": Field("name"), "shaft": Field("shaft"), **FRICTION_FIELDS},
        _friction("brake"),
        "a friction brake between a shaft and the housing",
    ),
    "one_way_clutch": ElementType(
        {
            "name": Field("name"),
            "a": Field("shaft_or_housing"),
            "b": Field("shaft"),
            "freewheel": Field("str", False, None, "name of the freewheel in the shift table"),
            **FRICTION_FIELDS,
        },
        _friction("one_way_clutch"),
        "a freewheel (w_b >= w_a) in parallel with a clutch",
    ),
}


def register(type_name: str, etype: ElementType) -> None:
    """Add a component type (the powertrain modules register engine, converter, road load)."""
    ELEMENT_TYPES[type_name] = etype
