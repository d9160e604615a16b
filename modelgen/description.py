"""Vehicle descriptions: the declarative file format (TOML) and its validation.

A vehicle is a planar multi-body system moving left to right. Geometry is given as horizontal
distances along the vehicle, positive towards the rear, measured from the centre of gravity of
the body a point belongs to.

- ``[parameters]``: named numbers (SI units). Every numeric field below is either a number or an
  expression in these names (``position = "-b1"``, the language of :mod:`.expressions`); a plain
  number becomes a parameter of its own named ``<element>_<field>``. Parameters are runtime
  inputs: a new mass is not a new model.
- ``[[bodies]]``: rigid bodies with ``mass`` (kg) and optional ``pitch_inertia`` (kg·m²; a body
  without it does not pitch). The first body is the vehicle's reference.
- ``[[articulations]]``: a pin joining ``body`` to the body ``on`` that carries it, at
  ``position_on`` behind the carrier's centre of gravity and ``position`` behind the hung body's
  (negative: ahead). The hung body's vertical displacement becomes dependent (eq 31).
- ``[[suspensions]]``: a spring ``stiffness`` (N/m) and dashpot ``damping`` (N·s/m) attached to
  ``body`` at ``position`` (m).
- ``[[axles]]``, front to rear, each one of
  * on a suspension: ``suspension``, ``unsprung_mass`` > 0 (kg), ``tyre_stiffness`` (N/m),
    ``tyre_damping`` (N·s/m): the axle has a vertical degree of freedom of its own;
  * on a body: ``body``, ``position``, ``tyre_stiffness``, ``tyre_damping`` and optional
    ``unsprung_mass`` carried rigidly by the body: the tyre is the only spring (sprung mass);
  * rigid contact: ``contact = "rigid"``, ``mass``, ``position`` behind the reference point
    (default 0) and ``inertia`` = ``none`` (a moving force, eq 3), ``vertical`` (a moving mass,
    eq 4) or ``convective`` (eq 5, full acceleration).

A description is refused beyond :data:`SIZE_LIMITS` before anything is derived, and a file
beyond :data:`MAX_FILE_BYTES` or not in UTF-8 before it is parsed.
"""

from __future__ import annotations

import keyword
import re
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

import sympy

from .builtin_models import MOVING_FORCE_SUFFIX, builtin_names, builtin_text, text_digest
from .errors import InputError, require_keys, require_number
from .expressions import NAMES, parse_field
from .tomlfile import read_toml

NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
INERTIA_KINDS = ("none", "vertical", "convective")
#: Names the functions of a generated module use besides the parameters (templates/vehicle.py.j2).
RESERVED = frozenset({"p", "out", "numpy", "float"})

#: The most entries of each table, checked before any is read. A road train of four trailers on
#: converter dollies has 8 bodies and 7 pins (a body hangs on one pin, the reference on none);
#: modular heavy-haulage trailers reach some 20 axle lines, each on a suspension of its own;
#: a parameter or two per field. The largest description these allow derives in seconds; how
#: deep pins may chain bodies is bounded by the energies' size (expressions.MAX_DERIVED_TERMS).
SIZE_LIMITS = {"bodies": 12, "articulations": 11, "suspensions": 20, "axles": 20,
               "parameters": 200}
#: A description file's size: the paper truck's is 2 kB.
MAX_FILE_BYTES = 1_000_000

FIELD_UNITS = {"mass": "kg", "pitch_inertia": "kg*m^2", "position": "m", "position_on": "m",
               "stiffness": "N/m", "damping": "N*s/m", "unsprung_mass": "kg",
               "tyre_stiffness": "N/m", "tyre_damping": "N*s/m"}
"""The SI unit of every numeric field."""

TOP_KEYS = {"name", "summary", "parameters", "bodies", "articulations", "suspensions", "axles"}
BODY_KEYS = {"name", "mass", "pitch_inertia"}
ARTICULATION_KEYS = {"body", "on", "position_on", "position"}
SUSPENSION_KEYS = {"name", "body", "position", "stiffness", "damping"}
AXLE_KEYS = {"name", "suspension", "body", "position", "unsprung_mass", "tyre_stiffness",
             "tyre_damping", "contact", "mass", "inertia"}


@dataclass(frozen=True)
class Body:
    name: str
    mass: sympy.Expr
    pitch_inertia: sympy.Expr | None


@dataclass(frozen=True)
class Articulation:
    body: str
    on: str
    position_on: sympy.Expr
    position: sympy.Expr


@dataclass(frozen=True)
class Suspension:
    name: str
    body: str
    position: sympy.Expr
    stiffness: sympy.Expr
    damping: sympy.Expr


@dataclass(frozen=True)
class Axle:
    """One axle. ``kind`` is ``suspended``, ``on_body`` or ``rigid``."""

    name: str
    kind: str
    suspension: str | None = None
    body: str | None = None
    position: sympy.Expr | None = None
    unsprung_mass: sympy.Expr = sympy.Integer(0)
    tyre_stiffness: sympy.Expr | None = None
    tyre_damping: sympy.Expr | None = None
    inertia: str = "none"


@dataclass(frozen=True)
class VehicleDescription:
    """A validated vehicle: symbolic fields plus the default value of every parameter."""

    name: str
    summary: str
    parameters: dict[str, float]
    bodies: tuple[Body, ...]
    articulations: tuple[Articulation, ...]
    suspensions: tuple[Suspension, ...]
    axles: tuple[Axle, ...]
    source: str
    #: (field, expression, lowest value, whether the lowest value itself is excluded): the
    #: ranges the fields were checked against, for re-checking overridden parameter values.
    bounds: tuple[tuple[str, sympy.Expr, float, bool], ...] = ()
    #: SI unit of each parameter, from the fields it stands in alone ('' if none or mixed)
    units: dict[str, str] = field(default_factory=dict)
    #: digest of a built-in's text (builtin_models.text_digest; '' for a file or a dict)
    digest: str = ""

    def symbol(self, name: str) -> sympy.Symbol:
        return sympy.Symbol(name, real=True)

    @property
    def has_moving_masses(self) -> bool:
        """Whether an axle carries a moving mass (eqs 4–5)."""
        return any(a.inertia != "none" for a in self.axles)

    def as_moving_forces(self) -> VehicleDescription:
        """The same vehicle with every moving mass a moving force of the same weight (eq 3),
        named ``<name>{MOVING_FORCE_SUFFIX}``; a built-in's variant keeps its text's digest."""
        return replace(self, name=f"{self.name}{MOVING_FORCE_SUFFIX}",
                       source=f"{self.source}, as moving forces",
                       summary=f"{self.summary}; its moving masses as moving forces",
                       axles=tuple(replace(a, inertia="none") for a in self.axles))


class _Reader:
    """Turns the raw TOML tables into symbolic fields, registering parameters as it goes."""

    def __init__(self, raw_parameters: dict):
        self.parameters: dict[str, float] = {}
        for name, value in raw_parameters.items():
            self._check_parameter_name(f"parameters.{name}", name)
            self.parameters[name] = require_number(f"parameters.{name}", value)
        self.symbols = {n: sympy.Symbol(n, real=True) for n in self.parameters}
        self.bounds: list[tuple[str, sympy.Expr, float, bool]] = []
        self.used_as: dict[str, set[str]] = {}

    @staticmethod
    def _check_name(field: str, name: object) -> str:
        if not isinstance(name, str) or not NAME.match(name) or name == "g":
            raise InputError(field, name, "a name of letters, digits and _ starting with a "
                                          "letter (and not 'g', kept for gravity)")
        return name

    @classmethod
    def _check_parameter_name(cls, field: str, name: object) -> str:
        """A parameter becomes a local variable of the generated functions."""
        cls._check_name(field, name)
        if keyword.iskeyword(name) or name in RESERVED or name in NAMES:
            raise InputError(field, name, "a name that is not a Python keyword, one of the "
                                          f"names the generated module uses {sorted(RESERVED)} "
                                          f"nor one of the expressions' {sorted(NAMES)}")
        return name

    def field(self, where: str, table: dict, key: str, owner: str, *, low=None,
              low_open=False, default=None) -> sympy.Expr:
        """A numeric field: a number (a new parameter) or an expression in parameters."""
        value = table.get(key, default)
        field = f"{where}.{key}"
        if value is None:
            raise InputError(field, None, "a value (the key is required)")
        if isinstance(value, str):
            expr, number = parse_field(field, value, self.symbols, self.parameters)
        elif isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(field, value, "a finite number, or an expression in the "
                                           "parameters as a string")
        else:
            number = require_number(field, value)
            name = f"{owner}_{key}"
            if name in self.parameters:
                raise InputError(field, value, f"a parameter name not already taken ({name})")
            self.parameters[name] = number
            self.symbols[name] = sympy.Symbol(name, real=True)
            expr = self.symbols[name]
        require_number(field, number, low=low, low_open=low_open)
        if low is not None:
            self.bounds.append((field, expr, float(low), low_open))
        alone = -expr if isinstance(-expr, sympy.Symbol) else expr
        if isinstance(alone, sympy.Symbol):
            self.used_as.setdefault(str(alone), set()).add(FIELD_UNITS[key])
        return expr

    def units(self) -> dict[str, str]:
        """Each parameter's unit: that of the fields it stands in alone, when they agree."""
        return {name: next(iter(self.used_as[name])) if len(self.used_as.get(name, ())) == 1
                else "" for name in self.parameters}


def _tables(raw: dict, key: str) -> list[dict]:
    tables = raw.get(key, [])
    if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
        raise InputError(key, tables, f"an array of tables [[{key}]]")
    return tables


def _unique_name(where: str, table: dict, taken: set[str]) -> str:
    name = _Reader._check_name(f"{where}.name", table.get("name"))
    if name in taken:
        raise InputError(f"{where}.name", name, "a name not used by another element")
    taken.add(name)
    return name


def parse_description(raw: dict, source: str = "<memory>") -> VehicleDescription:
    """Validate a raw description (the parsed TOML) and return it with symbolic fields."""
    require_keys("description", raw, TOP_KEYS, {"name", "axles"})
    name = raw["name"]
    if not isinstance(name, str) or not re.match(r"^[a-z][a-z0-9-]*$", name):
        raise InputError("name", name, "a lower-case name of letters, digits and '-'")
    summary = raw.get("summary", "")
    if not isinstance(summary, str):
        raise InputError("summary", summary, "a string")
    parameters = raw.get("parameters", {})
    if not isinstance(parameters, dict):
        raise InputError("parameters", parameters, "a table of name = number")
    tables = {key: _tables(raw, key) for key in ("bodies", "articulations", "suspensions",
                                                  "axles")}
    for key, most in SIZE_LIMITS.items():
        count = len(parameters if key == "parameters" else tables[key])
        if count > most:
            raise InputError(key, f"{count} entries", f"at most {most} entries")
    reader = _Reader(parameters)
    taken: set[str] = set()

    bodies = []
    for i, table in enumerate(tables["bodies"]):
        where = f"bodies[{i}]"
        require_keys(where, table, BODY_KEYS, {"name", "mass"})
        body = _unique_name(where, table, taken)
        inertia = (reader.field(where, table, "pitch_inertia", body, low=0, low_open=True)
                   if "pitch_inertia" in table else None)
        bodies.append(Body(body, reader.field(where, table, "mass", body, low=0, low_open=True),
                           inertia))
    body_names = [b.name for b in bodies]

    def body_ref(field: str, value: object) -> str:
        if value not in body_names:
            raise InputError(field, value, f"one of the bodies {body_names}")
        return value

    articulations, hung = [], set()
    for i, table in enumerate(tables["articulations"]):
        where = f"articulations[{i}]"
        require_keys(where, table, ARTICULATION_KEYS, ARTICULATION_KEYS)
        body = body_ref(f"{where}.body", table["body"])
        on = body_ref(f"{where}.on", table["on"])
        if body in hung:
            raise InputError(f"{where}.body", body, "a body hung on at most one articulation")
        if body == on or body == body_names[0]:
            raise InputError(f"{where}.body", body, "a body other than the carrier and the "
                                                    f"reference body {body_names[0]!r}")
        hung.add(body)
        articulations.append(Articulation(
            body, on, reader.field(where, table, "position_on", f"{body}_pin_on"),
            reader.field(where, table, "position", f"{body}_pin")))
    _check_connected(body_names, articulations)

    suspensions = []
    for i, table in enumerate(tables["suspensions"]):
        where = f"suspensions[{i}]"
        require_keys(where, table, SUSPENSION_KEYS, SUSPENSION_KEYS - {"damping"})
        susp = _unique_name(where, table, taken)
        suspensions.append(Suspension(
            susp, body_ref(f"{where}.body", table["body"]),
            reader.field(where, table, "position", susp),
            reader.field(where, table, "stiffness", susp, low=0, low_open=True),
            reader.field(where, table, "damping", susp, low=0, default=0.0)))

    axles = [_axle(i, table, reader, taken, body_ref, [s.name for s in suspensions])
             for i, table in enumerate(tables["axles"])]
    if not axles:
        raise InputError("axles", [], "at least one [[axles]] table")
    used = [a.suspension for a in axles if a.suspension]
    for susp in suspensions:
        if used.count(susp.name) != 1:
            raise InputError(f"suspensions.{susp.name}", used.count(susp.name),
                             "exactly one axle on each suspension")
    for body in bodies:
        carried = [a for a in axles if a.body == body.name] + \
                  [s for s in suspensions if s.body == body.name]
        if not carried and body.name not in {a.on for a in articulations}:
            raise InputError(f"bodies.{body.name}", "no support",
                             "a body carried by a suspension, an axle or an articulation")
    return VehicleDescription(name, summary, reader.parameters,
                              tuple(bodies), tuple(articulations), tuple(suspensions),
                              tuple(axles), source, tuple(reader.bounds), reader.units())


def _axle(i, table, reader, taken, body_ref, suspension_names) -> Axle:
    where = f"axles[{i}]"
    require_keys(where, table, AXLE_KEYS, {"name"})
    name = _unique_name(where, table, taken)
    contact = table.get("contact", "tyre")
    if contact == "rigid":
        require_keys(where, table, {"name", "contact", "mass", "inertia", "position"}, {"mass"})
        inertia = table.get("inertia", "none")
        if inertia not in INERTIA_KINDS:
            raise InputError(f"{where}.inertia", inertia, f"one of {list(INERTIA_KINDS)}")
        return Axle(name, "rigid", position=reader.field(where, table, "position", name,
                                                         default=0.0),
                    unsprung_mass=reader.field(where, table, "mass", name, low=0, low_open=True),
                    inertia=inertia)
    if contact != "tyre":
        raise InputError(f"{where}.contact", contact, "'tyre' (the default) or 'rigid'")
    for key in ("mass", "inertia"):
        if key in table:
            raise InputError(f"{where}.{key}", table[key], "absent unless contact = 'rigid'")
    tyre = dict(tyre_stiffness=reader.field(where, table, "tyre_stiffness", name, low=0,
                                            low_open=True),
                tyre_damping=reader.field(where, table, "tyre_damping", name, low=0,
                                          default=0.0))
    if ("suspension" in table) == ("body" in table):
        raise InputError(f"{where}.suspension", table.get("suspension"),
                         "either a suspension or a body (with a position), not both or neither")
    if "suspension" in table:
        if table["suspension"] not in suspension_names:
            raise InputError(f"{where}.suspension", table["suspension"],
                             f"one of the suspensions {suspension_names}")
        if "position" in table:
            raise InputError(f"{where}.position", table["position"],
                             "absent: a suspended axle sits under its suspension")
        return Axle(name, "suspended", suspension=table["suspension"],
                    unsprung_mass=reader.field(where, table, "unsprung_mass", name, low=0,
                                               low_open=True), **tyre)
    return Axle(name, "on_body", body=body_ref(f"{where}.body", table["body"]),
                position=reader.field(where, table, "position", name),
                unsprung_mass=reader.field(where, table, "unsprung_mass", name, low=0,
                                           default=0.0), **tyre)


def _check_connected(body_names: list[str], articulations: list[Articulation]) -> None:
    reached = {body_names[0]} if body_names else set()
    changed = True
    while changed:
        changed = False
        for a in articulations:
            if a.on in reached and a.body not in reached:
                reached.add(a.body)
                changed = True
    for name in body_names:
        if name not in reached:
            raise InputError(f"bodies.{name}", "not connected",
                             f"a body joined to {body_names[0]!r} through [[articulations]]")


def load_description(source: str | Path) -> VehicleDescription:
    """Read a built-in model by name (``paper-truck``) or a description file by path."""
    path = Path(source)
    if path.suffix != ".toml":
        if str(source) not in builtin_names():
            raise InputError("model", str(source),
                             f"a built-in model {builtin_names()} or a path to a .toml file")
        text = builtin_text(str(source))
        return replace(parse_description(tomllib.loads(text), f"builtin:{source}"),
                       digest=text_digest(text))
    return parse_description(read_toml(path, "model", MAX_FILE_BYTES), path.name)
