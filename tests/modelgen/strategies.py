"""Hypothesis strategies for random *valid* vehicle descriptions, as parsed TOML (raw dicts).

Two families, in realistic ranges of mass, inertia, stiffness and damping:

- :func:`rigid_trucks`: one pitching body on 2–4 axles;
- :func:`tractor_semitrailers`: a pitching tractor on 2 axles carrying, through an articulation
  (fifth wheel), a pitching semi-trailer on 1–3 axles.

Any axle may sit directly on its body (tyre only, ``body`` + ``position``, unsprung mass absent,
0 or carried rigidly) instead of on a suspension. Every numeric field is, at random, a plain
number (the library makes it a parameter of its own), a declared parameter referred to by name,
or for negative positions the expression ``"-name"``; trailer axles may share one set of
parameters (as the paper truck does). Axles are listed front to rear with at least 1 m between
neighbours, and the centre of gravity of each body lies between the supports that carry it, so
the static loads are positive for all but rare, strongly statically indeterminate draws; those
the library refuses are counted by ``test_mechanics.test_refused_draws_are_rare``.

:func:`assemble` evaluates such a raw dict independently of the library (NumPy, from the
kinematics y + d·θ and eq 31), as an oracle for the derived matrices and static loads.
"""

from __future__ import annotations

import functools
import json
import random
from dataclasses import dataclass

import numpy as np
import sympy
from hypothesis import assume, given, seed, settings
from hypothesis import strategies as st
from vbigen.modelgen.description import parse_description
from vbigen.modelgen.errors import InputError
from vbigen.modelgen.mechanics import GRAVITY as G
from vbigen.modelgen.mechanics import STANDARD_GRAVITY_M_S2, MechanicalModel, derive

GRAVITY = STANDARD_GRAVITY_M_S2

MASS_RANGE = {"truck": (3.0e3, 30.0e3), "tractor": (4.0e3, 9.0e3), "trailer": (8.0e3, 35.0e3)}
GYRATION_RANGE = {"truck": (1.0, 3.0), "tractor": (0.8, 1.5), "trailer": (2.0, 4.0)}  # m
UNSPRUNG_RANGE = (300.0, 1500.0)         # kg
SUSPENSION_STIFFNESS = (2.0e5, 2.0e6)    # N/m
SUSPENSION_DAMPING = (0.0, 4.0e4)        # N·s/m
TYRE_STIFFNESS = (8.0e5, 5.0e6)          # N/m
TYRE_DAMPING = (0.0, 5.0e3)              # N·s/m


def _float(low: float, high: float) -> st.SearchStrategy[float]:
    return st.floats(low, high, allow_nan=False, allow_infinity=False)


class _Values:
    """Emits numeric fields as a number, a declared parameter or ``-parameter``."""

    def __init__(self, draw):
        self.draw = draw
        self.parameters: dict[str, float] = {}

    def __call__(self, name: str, value: float) -> float | str:
        style = self.draw(st.sampled_from(("number", "parameter")))
        if style == "number":
            return float(value)
        return self.declare(name, value)

    def declare(self, name: str, value: float) -> str:
        """A declared parameter ``p_<name>`` holding |value|, referred to with its sign."""
        symbol = f"p_{name}"
        assert symbol not in self.parameters, symbol
        self.parameters[symbol] = abs(float(value))
        return f"-{symbol}" if value < 0 else symbol


def _body(draw, values: _Values, name: str, family: str) -> dict:
    mass = draw(_float(*MASS_RANGE[family]))
    radius = draw(_float(*GYRATION_RANGE[family]))
    return {"name": name, "mass": values(f"{name}_m", mass),
            "pitch_inertia": values(f"{name}_I", mass * radius ** 2)}


def _maybe(strategy: st.SearchStrategy[float]) -> st.SearchStrategy[float | None]:
    """A value, 0, or None: the key is left out and defaults to 0."""
    return st.one_of(st.none(), st.just(0.0), strategy)


def _axle_draw(draw, on_body: bool, shared: dict | None = None) -> dict:
    """The numbers of one axle (``shared``: those of a trailer group sharing parameters)."""
    if on_body:
        return {"on_body": True, "kt": draw(_float(*TYRE_STIFFNESS)),
                "ct": draw(_maybe(_float(*TYRE_DAMPING))),
                "mu": draw(_maybe(_float(200.0, 1200.0)))}
    if shared is not None:
        return {"on_body": False, **shared, "ct": None}
    return {"on_body": False, "k": draw(_float(*SUSPENSION_STIFFNESS)),
            "c": draw(_maybe(_float(*SUSPENSION_DAMPING))),
            "mu": draw(_float(*UNSPRUNG_RANGE)), "kt": draw(_float(*TYRE_STIFFNESS)),
            "ct": draw(_maybe(_float(*TYRE_DAMPING)))}


def _support_stiffness(axle: dict) -> float:
    """Vertical stiffness of an axle under its body: suspension and tyre in series."""
    if axle["on_body"]:
        return axle["kt"]
    return axle["k"] * axle["kt"] / (axle["k"] + axle["kt"])


def _axle_tables(values: _Values, axle: str, body: str, x: float, numbers: dict,
                 shared: dict | None = None) -> tuple[dict | None, dict]:
    """The TOML tables of one axle at ``x`` behind the cg of ``body``: (suspension, axle)."""

    def put(table: dict, key: str, name: str, number: float | None) -> None:
        if number is not None:
            table[key] = values(name, number)

    if numbers["on_body"]:
        table = {"name": axle, "body": body, "position": values(f"{axle}_x", x),
                 "tyre_stiffness": values(f"{axle}_kt", numbers["kt"])}
        put(table, "tyre_damping", f"{axle}_ct", numbers["ct"])
        put(table, "unsprung_mass", f"{axle}_mu", numbers["mu"])
        return None, table
    susp = {"name": f"s_{axle}", "body": body, "position": values(f"{axle}_x", x)}
    table = {"name": axle, "suspension": f"s_{axle}"}
    if shared is not None:
        susp.update(stiffness=shared["k"], damping=shared["c"])
        table.update(unsprung_mass=shared["mu"], tyre_stiffness=shared["kt"])
    else:
        susp["stiffness"] = values(f"{axle}_k", numbers["k"])
        put(susp, "damping", f"{axle}_c", numbers["c"])
        table["unsprung_mass"] = values(f"{axle}_mu", numbers["mu"])
        table["tyre_stiffness"] = values(f"{axle}_kt", numbers["kt"])
    put(table, "tyre_damping", f"{axle}_ct", numbers["ct"])
    return susp, table


def _description(name: str, values: _Values, bodies, articulations, suspensions, axles):
    raw = {"name": name, "summary": "drawn by Hypothesis", "bodies": bodies,
           "suspensions": [s for s in suspensions if s is not None], "axles": axles}
    if articulations:
        raw["articulations"] = articulations
    if values.parameters:
        raw["parameters"] = dict(values.parameters)
    return raw


@st.composite
def rigid_trucks(draw, n_axles: st.SearchStrategy[int] | None = None) -> dict:
    """One pitching body on 2–4 axles, 1–5.5 m apart.

    The centre of gravity is put at x̄ + t·σ, x̄ and σ the mean and spread of the axle
    positions weighted by their support stiffness k_i: the sprung weight then loads axle i
    by ∝ k_i (1 + t (x_i − x̄)/σ), positive for |t| < min sqrt(w_i / (1 − w_i)), w_i = k_i/Σk.
    """
    values = _Values(draw)
    n = draw(n_axles if n_axles is not None else st.integers(2, 4))
    body = _body(draw, values, "body", "truck")
    numbers = [_axle_draw(draw, on_body=draw(st.integers(0, 3)) == 0) for _ in range(n)]
    c = np.concatenate([[0.0], np.cumsum([draw(_float(1.0, 5.5)) for _ in range(n - 1)])])
    k = np.array([_support_stiffness(a) for a in numbers])
    w = k / k.sum()
    mean = float(w @ c)
    spread = float(np.sqrt(w @ (c - mean) ** 2))
    bound = float(np.min(np.sqrt(w / (1 - w))))
    cg = mean + draw(_float(-0.9, 0.9)) * bound * spread       # behind the front axle
    suspensions, axles = [], []
    for i, (ci, axle) in enumerate(zip(c, numbers, strict=True)):
        susp, table = _axle_tables(values, f"a{i + 1}", "body", float(ci - cg), axle)
        suspensions.append(susp)
        axles.append(table)
    return _description(f"truck-{n}", values, [body], [], suspensions, axles)


@st.composite
def tractor_semitrailers(draw, n_trailer_axles: st.SearchStrategy[int] | None = None) -> dict:
    """A tractor on 2 axles with a fifth wheel near its drive axle; a semi-trailer on 1–3.

    The trailer's first axle is 0.1–0.4 b4 behind its centre of gravity (b4 behind the fifth
    wheel; the paper truck has 0.31), so that the fifth wheel does not carry so much that the
    rear trailer axle lifts off, and a tridem has no axle on the body: one tyre-only axle,
    stiffer than the suspended ones, takes the group's load and lifts the rear axle in about
    one draw in twelve.
    """
    values = _Values(draw)
    n = draw(n_trailer_axles if n_trailer_axles is not None else st.integers(1, 3))
    tractor = _body(draw, values, "tractor", "tractor")
    trailer = _body(draw, values, "trailer", "trailer")
    b1 = draw(_float(0.3, 1.5))                        # front axle ahead of the tractor's cg
    b2 = draw(_float(3.0, 4.5)) - b1                   # drive axle behind it
    b5 = b2 + draw(_float(-0.8, 0.1))                  # fifth wheel, near the drive axle
    b4 = draw(_float(3.0, 7.0))                        # trailer cg behind the fifth wheel
    b3 = np.cumsum([draw(_float(0.1, 0.4)) * b4]
                   + [draw(_float(1.0, 1.5)) for _ in range(n - 1)])
    articulation = {"body": "trailer", "on": "tractor",
                    "position_on": values("b5", b5), "position": values("b4", -b4)}
    suspensions, axles = [], []
    for i, x in enumerate((-b1, b2)):
        numbers = _axle_draw(draw, on_body=draw(st.integers(0, 4)) == 0)
        susp, table = _axle_tables(values, f"t{i + 1}", "tractor", x, numbers)
        suspensions.append(susp)
        axles.append(table)
    shared = shared_numbers = None
    if n > 1 and draw(st.booleans()):
        shared_numbers = {"k": draw(_float(*SUSPENSION_STIFFNESS)),
                          "c": draw(_float(*SUSPENSION_DAMPING)),
                          "mu": draw(_float(*UNSPRUNG_RANGE)), "kt": draw(_float(*TYRE_STIFFNESS))}
        shared = {key: values.declare(f"trailer_{key}", v) for key, v in shared_numbers.items()}
    for i, x in enumerate(b3):
        on_body = shared is None and n < 3 and draw(st.integers(0, 4)) == 0
        numbers = _axle_draw(draw, on_body=on_body, shared=shared_numbers)
        susp, table = _axle_tables(values, f"r{i + 1}", "trailer", float(x), numbers, shared)
        suspensions.append(susp)
        axles.append(table)
    return _description(f"artic-2-{n}", values, [tractor, trailer], [articulation],
                        suspensions, axles)


def vehicles() -> st.SearchStrategy[dict]:
    """Either family."""
    return st.one_of(rigid_trucks(), tractor_semitrailers())


# --- drawn vehicles shared between tests ------------------------------------------------------

#: One seed per test session, so that every test decorated with :func:`given_vehicles` draws the
#: same vehicles and the derivation (the slow part, ~0.1–1 s each) is done once per vehicle
#: (:func:`derived` caches it); a new session draws new vehicles. A failing example is printed
#: by Hypothesis and replayed from its database.
SESSION_SEED = random.SystemRandom().randrange(2 ** 32)
N_VEHICLES = 12

#: A drawn description and a seed for the random parameter values a test evaluates it at.
CASES = st.tuples(vehicles(), st.integers(0, 2 ** 32 - 1))


def given_vehicles(test):
    """``@given(case=CASES)`` with the shared seed and example count, no deadline."""
    return seed(SESSION_SEED)(settings(max_examples=N_VEHICLES, deadline=None)(
        given(case=CASES)(test)))


@functools.cache
def _derive(key: str) -> MechanicalModel | InputError:
    try:
        return derive(parse_description(json.loads(key), "<hypothesis>"))
    except InputError as error:
        return error


def derived(raw: dict) -> MechanicalModel:
    """The derived model of a drawn description (cached).

    The rare draw the library refuses for a non-positive static load is assumed away, after
    checking that the independent assembly agrees that one load is not positive; how rare it
    is, ``test_mechanics.test_refused_draws_are_rare`` counts.
    """
    result = _derive(json.dumps(raw, sort_keys=True))
    if isinstance(result, InputError):
        if "static load of axle" in result.field:
            assert assemble(raw).static_loads.min() <= 1e-9 * assemble(raw).static_loads.max()
            assume(False)
        raise result
    return result


def random_values(model: MechanicalModel, rng: np.random.Generator, shape=()) -> np.ndarray:
    """Parameter sets (..., n) near the defaults: each value × U(0.8, 1.25), zero defaults
    (dampings, carried masses) U(0, 1000), g 9.81 × U(0.8, 1.25); in PARAMETERS order."""
    defaults = np.array([*model.description.parameters.values(), GRAVITY])
    factors = rng.uniform(0.8, 1.25, (*shape, defaults.size))
    return defaults * factors + (defaults == 0) * rng.uniform(0, 1000, factors.shape)


def symbol_values(model: MechanicalModel, values: np.ndarray) -> dict:
    """One parameter set as the ``{symbol: value}`` that mechanics.numeric takes."""
    names = [*model.description.parameters, "g"]
    return {G if n == "g" else sympy.Symbol(n, real=True): float(v)
            for n, v in zip(names, values, strict=True)}


# --- independent numeric oracle --------------------------------------------------------------


@dataclass(frozen=True)
class Assembled:
    """A drawn description evaluated numerically at its default values."""

    dofs: tuple[str, ...]
    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    gravity: np.ndarray
    wheel_map: np.ndarray
    tyre_stiffness: np.ndarray
    axle_x: np.ndarray
    total_mass: float
    static_loads: np.ndarray


def value(raw: dict, field: float | str | None, default: float = 0.0) -> float:
    """A field as drawn above: a number, ``name`` or ``-name`` of a declared parameter."""
    if field is None:
        return default
    if isinstance(field, str):
        sign = -1.0 if field.startswith("-") else 1.0
        return sign * raw["parameters"][field.lstrip("-")]
    return float(field)


def assemble(raw: dict) -> Assembled:
    """M, C, K, f_g, W and the static loads of a drawn description, written out directly."""
    bodies = raw["bodies"]
    hung = {a["body"]: a for a in raw.get("articulations", [])}
    dofs = [f"{b['name']}.{kind}" for b in bodies
            for kind in (("pitch",) if b["name"] in hung else ("y", "pitch"))]
    dofs += [f"{a['name']}.y" for a in raw["axles"] if "suspension" in a]
    n = len(dofs)
    unit = {d: np.eye(n)[i] for i, d in enumerate(dofs)}
    pitch = {b["name"]: unit[f"{b['name']}.pitch"] for b in bodies}
    heave, x_cg = {}, {}
    for b in bodies:                                   # carriers come first in our draws
        pin = hung.get(b["name"])
        if pin is None:
            heave[b["name"]], x_cg[b["name"]] = unit[f"{b['name']}.y"], 0.0
        else:                                          # eq 31: y_S = y_T + b5 θ_T + b4 θ_S
            on, d_on, d = pin["on"], value(raw, pin["position_on"]), value(raw, pin["position"])
            heave[b["name"]] = heave[on] + d_on * pitch[on] - d * pitch[b["name"]]
            x_cg[b["name"]] = x_cg[on] + d_on - d
    M, C, K = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
    f_g = np.zeros(n)
    total = 0.0
    for b in bodies:
        m, inertia = value(raw, b["mass"]), value(raw, b["pitch_inertia"])
        h, p = heave[b["name"]], pitch[b["name"]]
        M += m * np.outer(h, h) + inertia * np.outer(p, p)
        f_g -= m * GRAVITY * h
        total += m
    suspensions = {s["name"]: s for s in raw["suspensions"]}
    wheels, kt, x_axle = [], [], []
    for a in raw["axles"]:
        if "suspension" in a:
            s = suspensions[a["suspension"]]
            d = value(raw, s["position"])
            w = unit[f"{a['name']}.y"]
            stroke = heave[s["body"]] + d * pitch[s["body"]] - w
            K += value(raw, s["stiffness"]) * np.outer(stroke, stroke)
            C += value(raw, s.get("damping")) * np.outer(stroke, stroke)
            body = s["body"]
        else:
            body, d = a["body"], value(raw, a["position"])
            w = heave[body] + d * pitch[body]
        mu = value(raw, a.get("unsprung_mass"))
        M += mu * np.outer(w, w)
        f_g -= mu * GRAVITY * w
        total += mu
        K += value(raw, a["tyre_stiffness"]) * np.outer(w, w)
        C += value(raw, a.get("tyre_damping")) * np.outer(w, w)
        wheels.append(w)
        kt.append(value(raw, a["tyre_stiffness"]))
        x_axle.append(x_cg[body] + d)
    W, kt = np.array(wheels), np.array(kt)
    loads = -kt * (W @ np.linalg.solve(K, f_g))
    return Assembled(tuple(dofs), M, C, K, f_g, W, kt, np.array(x_axle), total, loads)
