"""The bridge: an Euler–Bernoulli beam discretised by central finite differences.

Eq 8 on N elements of length Δx, unknowns y_i at the nodes that may move (y upward positive):

    M ÿ + C ẏ + K y = f,

with f the nodal load intensities (N/m, upward positive), M the nodal masses per length and C
the damping of eq 8–9 or one of its alternatives. On the paper's beam, one uniform hinged span
(``Beam.is_simple``), the unknowns are y_1..y_{N-1}, M = μI and K = EI D4/Δx⁴ with the stencil
of eq 16 or 17 and the hinged ends imposed by odd reflection (ghost nodes, DESIGN §3), which
makes K diagonal in the discrete sine basis: stiffness, frequencies and damping are given mode
by mode. Any other beam (continuous, elastically supported, restrained or varying) takes K
from its discrete strain energy (``beam_operator``, DESIGN §10.3) and its modes from the
generalised eigenproblem, computed once per beam.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import cached_property, lru_cache
from numbers import Integral

import numpy as np

from ..generated import fd_stencils
from ..modelgen.errors import InputError, require_keys, require_number
from ..modelgen.grid import BEAM_STENCILS, MOMENT_STENCILS, hinged_ghost, offsets
from . import beam_operator
from .limits import MAX_ELEMENTS, MAX_SECTION_POINTS, MAX_SPANS

DAMPING_MODELS = ("mass", "modal", "rayleigh", "none")
"""Eq 8–9's mass-proportional 2μξω_1 (the paper), ξ in every mode, Rayleigh, undamped."""


SUPPORT_ROUNDING = 1e-9
"""A point within this fraction of the span of a support is on the span: positions x0 + vt +
at²/2 round to about 1e-15 L, and an adaptive grid puts a step at the instant an axle
reaches a support, where rounding alone would decide whether its load counts in the
reactions, or which side of a deck-only road profile's step at the support it sees."""


def span_bounds_m(span_m: float) -> tuple[float, float]:
    """The x (m) from and to which a point is on the span, 0 ≤ x ≤ L (to SUPPORT_ROUNDING)."""
    margin = SUPPORT_ROUNDING * span_m
    return -margin, span_m + margin


def on_span(x_m: np.ndarray, span_m: float) -> np.ndarray:
    """Whether each axle position is on the span, 0 ≤ x ≤ L (to SUPPORT_ROUNDING)."""
    low, high = span_bounds_m(span_m)
    return (x_m >= low) & (x_m <= high)

def _sample(y, weights) -> np.ndarray:
    """w_i y[..., i] + w_{i+1} y[..., i+1] for (i, w_i, w_{i+1}) from Beam.point_weights."""
    index, w_left, w_right = weights
    y = np.asarray(y, float)
    return w_left * y[..., index] + w_right * y[..., index + 1]


def _readonly(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array


@lru_cache
def _hinged_difference_matrix(derivative: int, points: int, n_elements: int) -> np.ndarray:
    """Δx^d times the central difference operator on the interior nodes, ghosts folded in."""
    weights = fd_stencils.WEIGHTS[(derivative, points)]
    matrix = np.zeros((n_elements - 1, n_elements - 1))
    for row, node in enumerate(range(1, n_elements)):
        for k, w in zip(offsets(points), weights, strict=True):
            sign, image = hinged_ghost(node + k, n_elements)
            if 0 < image < n_elements:
                matrix[row, image - 1] += sign * float(w)
    return _readonly(matrix)


def _symbol(derivative: int, points: int):
    """θ ↦ Σ_k w_k cos(kθ) as a numpy function, in the cancellation-free half-angle form."""
    return fd_stencils.SINE_SYMBOL[(derivative, points)]


def _require_points(field: str, value: object, stencils: dict, equations: str) -> None:
    if isinstance(value, bool) or not isinstance(value, Integral) or value not in stencils:
        raise InputError(field, value, f"one of {list(stencils)} points ({equations})")


@dataclass(frozen=True)
class Section:
    """A section varying along the deck: EI (N·m²) and/or μ (kg/m) tabulated at x (m, from
    the left end, 0 to L), linear between the points; None keeps the beam's constant value."""

    x_m: tuple[float, ...]
    flexural_rigidity_n_m2: tuple[float, ...] | None = None
    mass_per_length_kg_m: tuple[float, ...] | None = None

    def check(self, length_m: float) -> None:
        """Refuse a table that is not a section of a deck of ``length_m``, naming the key."""
        x = _numbers("section.x", self.x_m, MAX_SECTION_POINTS)
        if len(x) < 2 or np.any(np.diff(x) <= 0):
            raise InputError("section.x", self.x_m, "at least two strictly increasing "
                             "positions (m)")
        if abs(x[0]) > SUPPORT_ROUNDING * length_m \
                or abs(x[-1] - length_m) > SUPPORT_ROUNDING * length_m:
            raise InputError("section.x", self.x_m, f"positions from 0 to the deck's length "
                             f"{length_m:g} m (the table covers the whole deck, no more)")
        for field in ("flexural_rigidity_n_m2", "mass_per_length_kg_m"):
            values = getattr(self, field)
            if values is None:
                continue
            v = _numbers(f"section.{field}", values, MAX_SECTION_POINTS)
            if len(v) != len(x) or np.any(v <= 0):
                raise InputError(f"section.{field}", values, f"{len(x)} positive values, one "
                                 "per section.x")
        if self.flexural_rigidity_n_m2 is None and self.mass_per_length_kg_m is None:
            raise InputError("section", self.x_m, "a table of EI or mass (or both) over x")

    def at(self, field: str, x_m: np.ndarray, constant: float) -> np.ndarray:
        """The tabulated ``field`` at x, linear between the points (``constant`` if absent)."""
        values = getattr(self, field)
        if values is None:
            return np.full(np.shape(x_m), constant)
        return np.interp(x_m, self.x_m, values)


def require_spans(spans: object) -> tuple[float, ...]:
    """The span lengths of a continuous beam (m, from the left), or a refusal of ``spans_m``."""
    values = _numbers("spans_m", spans, MAX_SPANS)
    if not len(values) or np.any(values <= 0):
        raise InputError("spans_m", spans, f"1 to {MAX_SPANS} positive span lengths (m), from "
                         "the left")
    return tuple(map(float, values))


def _numbers(field: str, values: object, most: int) -> np.ndarray:
    if not isinstance(values, (list, tuple)) or len(values) > most or any(
            isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)
            for v in values):
        raise InputError(field, values, f"a list of at most {most} finite numbers")
    return np.array(values, float)


@dataclass(frozen=True)
class Beam:
    """The bridge of eq 8: an Euler–Bernoulli beam and its finite-difference model (section 4).

    One simply supported prismatic span by default (the paper's); ``spans_m`` makes it
    continuous over interior supports, ``support_stiffness_n_m`` makes supports elastic,
    ``end_rotational_stiffness_n_m_rad`` restrains its ends and ``section`` varies EI and μ
    along it (``beam_operator``). ``span_m`` is the deck's length L between the end supports.
    """

    span_m: float
    youngs_modulus_pa: float
    inertia_m4: float
    mass_per_length_kg_m: float
    damping_ratio: float = 0.03
    damping: str = "mass"
    elements: int = 200
    stencil: int = 5
    moment_stencil: int = 5
    section_height_m: float | None = None
    spans_m: tuple[float, ...] | None = None            # from the left; None: one span of L
    support_stiffness_n_m: tuple[float, ...] | None = None  # per support; inf rigid; None all
    end_rotational_stiffness_n_m_rad: tuple[float, float] = (0.0, 0.0)  # 0 hinged, inf clamped
    section: Section | None = None

    def __post_init__(self):
        for field in ("span_m", "youngs_modulus_pa", "inertia_m4", "mass_per_length_kg_m"):
            require_number(field, getattr(self, field), low=0.0, low_open=True)
        require_number("damping_ratio", self.damping_ratio, low=0.0, high=1.0, high_open=True)
        if self.damping not in DAMPING_MODELS:
            raise InputError("damping", self.damping, f"one of {list(DAMPING_MODELS)}")
        if isinstance(self.elements, bool) or not isinstance(self.elements, Integral) \
                or not 6 <= self.elements <= MAX_ELEMENTS:
            raise InputError("elements", self.elements, f"an integer in [6, {MAX_ELEMENTS}] "
                             "(room for the 7-point stencil; the memory of dense matrices)")
        _require_points("stencil", self.stencil, BEAM_STENCILS, "eq 16 or eq 17")
        _require_points("moment_stencil", self.moment_stencil, MOMENT_STENCILS,
                        "eq 28 or eq 29")
        if self.section_height_m is not None:
            require_number("section_height_m", self.section_height_m, low=0.0, low_open=True)
        self._check_supports()
        if self.section is not None:
            self.section.check(self.span_m)
            if self.section.flexural_rigidity_n_m2 is not None \
                    and self.section_height_m is not None:
                raise InputError("section_height_m", self.section_height_m,
                                 "absent with a section.EI table (the stress of a varying "
                                 "section needs its height along x, which is not modelled)")
        if not self.is_simple and self.stencil != 5:
            raise InputError("stencil", self.stencil, "5 for a continuous, elastically "
                             "supported, restrained or varying beam (its operator is the "
                             "strain energy's, eq 16); 7 needs one uniform hinged span")

    def _check_supports(self) -> None:
        spans = self.spans
        if self.spans_m is not None:
            values = np.array(require_spans(self.spans_m))
            if abs(values.sum() - self.span_m) > SUPPORT_ROUNDING * self.span_m:
                raise InputError("span_m", self.span_m, f"the sum of the spans, "
                                 f"{values.sum():g} m")
        nodes = self.supports_m / self.dx_m
        if np.any(np.abs(nodes - np.round(nodes)) > SUPPORT_ROUNDING * self.elements) \
                or np.any(np.diff(np.round(nodes)) < 2):
            raise InputError("elements", self.elements, "a mesh with a node on every support "
                             "and at least two elements per span: each span a whole number "
                             f"of elements of L/N (spans {list(spans)} m)")
        if self.support_stiffness_n_m is not None:
            values = self.support_stiffness_n_m
            if not isinstance(values, (list, tuple)) or len(values) != len(spans) + 1 or any(
                    isinstance(k, bool) or not isinstance(k, (int, float)) or math.isnan(k)
                    or k <= 0 for k in values):
                raise InputError("support_stiffness_n_m", values, f"{len(spans) + 1} "
                                 "stiffnesses > 0 (N/m), one per support from the left, "
                                 "inf for a rigid support (k = 0 would leave a mechanism)")
        ends = self.end_rotational_stiffness_n_m_rad
        if not isinstance(ends, (list, tuple)) or len(ends) != 2 or any(
                isinstance(k, bool) or not isinstance(k, (int, float)) or math.isnan(k)
                or k < 0 for k in ends):
            raise InputError("end_rotational_stiffness_n_m_rad", ends, "[left, right] "
                             "rotational stiffnesses ≥ 0 (N·m/rad): 0 hinged, inf clamped")

    # -- geometry -----------------------------------------------------------------------------

    @property
    def spans(self) -> tuple[float, ...]:
        """The span lengths from the left (m)."""
        return (self.span_m,) if self.spans_m is None else tuple(map(float, self.spans_m))

    @cached_property
    def supports_m(self) -> np.ndarray:
        """Positions of the supports from the left end (m), both ends included."""
        return _readonly(np.concatenate([[0.0], np.cumsum(self.spans)]))

    @cached_property
    def support_nodes(self) -> tuple[int, ...]:
        """The node n (x_n = nΔx) of each support."""
        return tuple(int(n) for n in np.round(self.supports_m / self.dx_m))

    @cached_property
    def span_unknowns(self) -> tuple[np.ndarray, ...]:
        """Per span, the indices of the unknowns strictly inside it (its supports left out)."""
        nodes = np.arange(self.layout.first, self.layout.last + 1)
        return tuple(_readonly(np.flatnonzero((nodes > a) & (nodes < b))) for a, b in
                     zip(self.support_nodes[:-1], self.support_nodes[1:], strict=True))

    @property
    def support_unknowns(self) -> tuple[int | None, ...]:
        """Per support, the index of its node among the unknowns (None where it is not one:
        a rigid end support)."""
        lay = self.layout
        return tuple(n - lay.first if lay.first <= n <= lay.last else None
                     for n in self.support_nodes)

    @property
    def interior_supports(self) -> range:
        """Indices (0-based, from the left) of the supports between two spans."""
        return range(1, len(self.support_nodes) - 1)

    @property
    def support_stiffnesses(self) -> tuple[float, ...]:
        """k_s of every support (N/m), inf for rigid."""
        return (tuple(float(k) for k in self.support_stiffness_n_m)
                if self.support_stiffness_n_m is not None else (math.inf,) * len(self.supports_m))

    @property
    def is_simple(self) -> bool:
        """One uniform span, rigid hinged ends: the paper's beam, diagonal in the sine basis."""
        return (len(self.spans) == 1 and self.section is None
                and all(k == math.inf for k in self.support_stiffnesses)
                and tuple(self.end_rotational_stiffness_n_m_rad) == (0.0, 0.0))

    @cached_property
    def layout(self) -> beam_operator.Layout:
        return beam_operator.layout(self.elements, self.support_nodes,
                                    tuple(k == math.inf for k in self.support_stiffnesses))

    @property
    def n_unknowns(self) -> int:
        """Unknowns y_i: the nodes that may move, and those pinned on interior supports."""
        return self.layout.n

    @property
    def n_modes(self) -> int:
        """Modes of the FD beam: one per unknown that moves."""
        return int(self.n_unknowns - self.pinned.sum())

    @property
    def pinned(self) -> np.ndarray:
        """(n,) True for the unknowns on a rigid interior support (y = 0)."""
        return self.layout.pinned

    @property
    def flexural_rigidity_n_m2(self) -> float:
        """EI (N·m²) of the constant section (``rigidity_at_nodes`` along a varying one)."""
        return self.youngs_modulus_pa * self.inertia_m4

    @property
    def dx_m(self) -> float:
        """Element length Δx = L/N (m)."""
        return self.span_m / self.elements

    @cached_property
    def node_positions_m(self) -> np.ndarray:
        """Positions x_n = nΔx of the unknowns (m): nodes 1..N-1 between rigid end supports."""
        return _readonly(np.arange(self.layout.first, self.layout.last + 1) * self.dx_m)

    @cached_property
    def rigidity_at_nodes(self) -> np.ndarray:
        """EI (N·m²) at every node 0..N."""
        x = np.arange(self.elements + 1) * self.dx_m
        if self.section is None:
            return _readonly(np.full(len(x), self.flexural_rigidity_n_m2))
        return _readonly(self.section.at("flexural_rigidity_n_m2", x,
                                         self.flexural_rigidity_n_m2))

    @cached_property
    def mass_vector_kg_m(self) -> np.ndarray:
        """μ of each unknown (kg/m): the node's length share of the deck's mass per Δx (half at
        an end node); on a pinned unknown the same, though it never moves."""
        x = self.node_positions_m
        mu = (np.full(len(x), self.mass_per_length_kg_m) if self.section is None else
              self.section.at("mass_per_length_kg_m", x, self.mass_per_length_kg_m))
        ends = (np.arange(self.layout.first, self.layout.last + 1) % self.elements) == 0
        return _readonly(np.where(ends, 0.5, 1.0) * mu)

    # -- stiffness and moment (eqs 16, 17, 28, 29) --------------------------------------------

    @property
    def _operator(self):
        """K, E and the beam's rows of ``beam_operator.energy_stiffness`` (cached per beam)."""
        return _energy_operator(self)

    def stiffness_matrix(self) -> np.ndarray:
        """K, n × n, symmetric, per unit length (N/m², N/m per m): EI D4/Δx⁴ with the hinged
        stencil of eq 16 or 17 on one uniform span, else the strain energy's
        (``beam_operator``), with zero rows and columns at pinned unknowns."""
        if self.is_simple:
            d4 = _hinged_difference_matrix(*BEAM_STENCILS[self.stencil], self.elements)
            return self.flexural_rigidity_n_m2 / self.dx_m ** 4 * d4
        return self._operator[0].copy()

    def curvature_matrix(self) -> np.ndarray:
        """y'' = D2_m y/Δx² at the unknown nodes (1/m per m of deflection), D2_m the moment
        stencil of eq 28 or 29 through the supports' and ghosts' values."""
        if self.is_simple:
            d2 = _hinged_difference_matrix(*MOMENT_STENCILS[self.moment_stencil], self.elements)
            return d2 / self.dx_m ** 2
        weights = fd_stencils.WEIGHTS[MOMENT_STENCILS[self.moment_stencil]]
        return beam_operator.curvature_operator(self.layout, self._operator[1], weights,
                                                self.dx_m)

    def moment_matrix(self) -> np.ndarray:
        """Bending moment at the unknown nodes, M = EI y'' (N·m per m of deflection).

        Sagging is positive: with y upward, a downward load bends the beam concave up
        (y < 0 with y'' > 0 at mid-span), and M = EI y'' > 0 there; over an interior support
        of a continuous beam M < 0 (hogging).
        """
        if self.is_simple:
            d2 = _hinged_difference_matrix(*MOMENT_STENCILS[self.moment_stencil], self.elements)
            return self.flexural_rigidity_n_m2 / self.dx_m ** 2 * d2
        rigidity = self.rigidity_at_nodes[np.arange(self.layout.first, self.layout.last + 1)]
        return rigidity[:, None] * self.curvature_matrix()

    def extreme_fibre_stress_pa(self, moment_n_m) -> np.ndarray:
        """σ = M (h/2)/I (eqs 25–27), sign of M: sagging puts the bottom fibre in tension."""
        if self.section_height_m is None:
            raise InputError("section_height_m", None, "a section height (m) to report stresses")
        return np.asarray(moment_n_m, float) * (self.section_height_m / 2) / self.inertia_m4

    # -- free vibration: the sine basis, or the generalised eigenproblem ----------------------

    @property
    def _modes(self) -> tuple[np.ndarray, np.ndarray]:
        """``_beam_modes`` of this beam, cached without what does not change the modes (the
        damping and the section height), so that beams differing only there share them."""
        return _beam_modes(dataclasses.replace(self, damping="none", damping_ratio=0.0,
                                               section_height_m=None))

    @property
    def modal_shapes(self) -> np.ndarray:
        """Φ (n × modes): the DST-I matrix S[n-1, j-1] = sqrt(2/N) sin(jπn/N) on the simple
        beam (orthonormal, SᵀKS diagonal); else the mass-orthogonal FD modes, Φᵀ diag(m) Φ =
        μ I, ascending. Modes are the free unknowns' (as many as those)."""
        return _readonly(self._modes[1])

    @property
    def modal_stiffness_n_per_m2(self) -> np.ndarray:
        """k_j = Φ_jᵀ K Φ_j (N/m²): on the simple beam EI Σ_k w_k cos(k jπ/N)/Δx⁴, the
        eigenvalues of K (sine_symbol); its modal mass is μ in both cases."""
        return _readonly(self._modes[0])

    @cached_property
    def frequencies_rad_s(self) -> np.ndarray:
        """Natural circular frequencies of the FD beam, ω_j = sqrt(k_j/μ), ascending."""
        k = self.modal_stiffness_n_per_m2
        return _readonly(np.sqrt(np.maximum(k, 0.0) / self.mass_per_length_kg_m))

    def exact_frequencies_rad_s(self, j) -> np.ndarray:
        """Eq 10: ω_j = (jπ/L)² sqrt(EI/μ) of the continuous simply supported span."""
        j = np.asarray(j, float)
        return (j * np.pi / self.span_m) ** 2 \
            * np.sqrt(self.flexural_rigidity_n_m2 / self.mass_per_length_kg_m)

    # -- damping (eqs 8-9) --------------------------------------------------------------------

    @cached_property
    def modal_damping(self) -> np.ndarray:
        """c_j (N·s/m²) in μ q̈_j + c_j q̇_j + k_j q_j = load_j, by the chosen damping model.

        "mass": C = 2ξω_1 M, c_j = 2μξω_1 for every j (eq 8–9, ω_b = ξω_1), ω_1 from eq 10 on
        the simple beam, else the FD fundamental; "modal": c_j = 2μξω_j; "rayleigh":
        c_j = αμ + βk_j with ratio ξ at FD modes 1 and 2; "none": c_j = 0.
        """
        mu, xi, omega = self.mass_per_length_kg_m, self.damping_ratio, self.frequencies_rad_s
        if self.damping == "mass":
            first = self.exact_frequencies_rad_s(1) if self.is_simple else omega[0]
            damping = np.full_like(omega, 2 * mu * xi * first)
        elif self.damping == "modal":
            damping = 2 * mu * xi * omega
        elif self.damping == "rayleigh":
            alpha = 2 * xi * omega[0] * omega[1] / (omega[0] + omega[1])
            beta = 2 * xi / (omega[0] + omega[1])
            damping = alpha * mu + beta * self.modal_stiffness_n_per_m2
        else:
            damping = np.zeros_like(omega)
        return _readonly(damping)

    @cached_property
    def damping_ratios(self) -> np.ndarray:
        """ζ_j = c_j/(2μω_j): the fraction of critical damping each FD mode receives."""
        return _readonly(self.modal_damping
                         / (2 * self.mass_per_length_kg_m * self.frequencies_rad_s))

    def damping_matrix(self) -> np.ndarray:
        """C with Φᵀ C Φ = diag(c_j): M Φ diag(c_j) Φᵀ M/μ² (S diag(c_j) Sᵀ on the simple beam)
        on the unknowns (N·s/m²: load intensity per m/s)."""
        shapes = self.modal_shapes
        if not self.is_simple:
            shapes = shapes * (self.mass_vector_kg_m / self.mass_per_length_kg_m)[:, None]
        return (shapes * self.modal_damping) @ shapes.T

    # -- point loads and the deflection under a wheel (DESIGN §3) -----------------------------

    def element_at(self, x_m) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Left node n (0..N-1) of the element holding each x, ξ = (x - x_n)/Δx, and whether
        x is on [0, L] (to rounding, ``on_span``; off the span n = 0 and ξ = 0)."""
        x = np.asarray(x_m, float)
        inside = on_span(x, self.span_m)
        scaled = np.where(inside, np.clip(x, 0.0, self.span_m), 0.0) / self.dx_m
        node = np.clip(np.floor(scaled), 0, self.elements - 1).astype(int)
        return node, scaled - node, inside

    @cached_property
    def moving_nodes(self) -> np.ndarray:
        """(N + 1,) bool: whether each node 0..N moves (an unknown, not pinned)."""
        lay = self.layout
        moves = np.zeros(self.elements + 1, bool)
        moves[lay.first:lay.last + 1] = ~lay.pinned
        return _readonly(moves)

    def _on_unknowns(self, node, w_node, w_next) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Weights on nodes n, n+1 as weights on unknowns i, i+1, dropping the nodes that do
        not move (rigid supports: their load goes straight into the support)."""
        lay = self.layout
        moves = self.moving_nodes
        w_node = np.where(moves[node], w_node, 0.0)
        w_next = np.where(moves[node + 1], w_next, 0.0)
        index = np.clip(node - lay.first, 0, lay.n - 2)
        left_out, right_out = node < lay.first, node + 1 > lay.last   # an end support's element
        w_left = np.where(left_out, w_next, np.where(right_out, 0.0, w_node))
        w_right = np.where(left_out, 0.0, np.where(right_out, w_node, w_next))
        return index, w_left, w_right

    def point_weights(self, x_m) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Linear interpolation of the unknowns at points: (i, w_i, w_{i+1}), vectorised.

        A point at x between nodes n and n+1 (ξ = (x - x_n)/Δx) has weights 1 - ξ and ξ on those
        nodes. Indices count unknowns and are chosen so that i and i+1 are always unknowns; the
        weight of a node that does not move (a rigid support, y = 0), and both weights of a
        point outside [0, L], are zero. The value at x is w_i y[i] + w_{i+1} y[i+1].
        """
        node, xi, on_span = self.element_at(x_m)
        return self._on_unknowns(node, np.where(on_span, 1 - xi, 0.0), np.where(on_span, xi, 0.0))

    def point_slope_weights(self, x_m) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """d/dx of point_weights, (i, w_i', w_{i+1}') in 1/m: the deck slope y' under a wheel.

        The slope of the interpolated deck is (y_{n+1} - y_n)/Δx, with y = 0 at a rigid
        support node, as the convective rate v y' of the tyre force needs (DESIGN §5); zero
        off [0, L].
        """
        node, _, on_span = self.element_at(x_m)
        rate = np.where(on_span, 1 / self.dx_m, 0.0)
        return self._on_unknowns(node, -rate, rate)

    def load_vector(self, x_m, force_n) -> np.ndarray:
        """Nodal load intensities f (N/m, upward positive) of point forces F at x.

        ``force_n`` is positive downward (a wheel pressing on the deck), so it enters eq 8 as
        -F δ(x - x_F), spread on the two nearest nodes as -F(1 - ξ)/Δx and -Fξ/Δx.
        """
        index, w_left, w_right = self.point_weights(x_m)
        force = np.broadcast_to(np.asarray(force_n, float), index.shape)
        load = np.zeros(self.n_unknowns)
        np.add.at(load, index, -force * w_left / self.dx_m)
        np.add.at(load, index + 1, -force * w_right / self.dx_m)
        return load

    def deflection_at(self, y, x_m) -> np.ndarray:
        """Deflection (m, upward positive) at points x from the unknowns y[..., n]."""
        return _sample(y, self.point_weights(x_m))

    def slope_at(self, y, x_m) -> np.ndarray:
        """Deck slope y' (m/m) at points x from the unknowns y[..., n]."""
        return _sample(y, self.point_slope_weights(x_m))

    # -- static responses (eq 1) --------------------------------------------------------------

    @property
    def stiffness_factor(self):
        """The Cholesky factor of K, pinned unknowns held by a unit spring (their loads are
        zero, so they stay at y = 0): the static responses K y = f (cached per beam)."""
        return _stiffness_factor(self)

    def static_deflection(self, x_m, force_n) -> np.ndarray:
        """Deflections y (m, upward) at the unknowns solving K y = f for downward forces."""
        import scipy.linalg  # here: a batched run on the sine basis needs no SciPy

        return scipy.linalg.cho_solve(self.stiffness_factor, self.load_vector(x_m, force_n))

    def static_moment(self, x_m, force_n) -> np.ndarray:
        """Moment (N·m, sagging +) at the unknown nodes under downward point forces at x."""
        return self.moment_matrix() @ self.static_deflection(x_m, force_n)

    @property
    def moment_influence(self) -> np.ndarray:
        """Moment at every unknown node per unit nodal load intensity, M K⁻¹ (N·m per N/m),
        n × n (cached per beam)."""
        return _moment_influence(self)

    @property
    def reaction_influence(self) -> np.ndarray:
        """R (supports × nodes 0..N): the reactions (N, upward) of a unit downward force at
        each node, from the beam's discrete equilibrium (DESIGN §1.10): at a rigid support
        the force its node's elastic row puts on it, at an elastic one −k_s y_s; a force on a
        rigid support node goes into it. The lever rule on one span (cached per beam)."""
        return _reaction_influence(self)

    def static_reactions(self, x_m, force_n) -> np.ndarray:
        """Reactions (N, upward) at every support of downward point forces F at x."""
        return self.reaction_weights(x_m) @ np.broadcast_to(np.asarray(force_n, float),
                                                            np.shape(x_m))

    def reaction_weights(self, x_m) -> np.ndarray:
        """(..., supports, A): the reaction of each support per unit force at each point x
        (``reaction_influence`` interpolated like the load; zero off [0, L])."""
        node, xi, inside = self.element_at(x_m)
        left, right = np.where(inside, 1 - xi, 0.0), np.where(inside, xi, 0.0)
        # one support's row at a time: a gather from a contiguous row, a contiguous result
        return np.stack([left * row[node] + right * row[node + 1]
                         for row in self.reaction_influence], axis=-2)


@lru_cache(maxsize=4)
def _stiffness_factor(beam: Beam):
    import scipy.linalg  # here: a batched run on the sine basis needs no SciPy

    K = beam.stiffness_matrix()
    K[beam.pinned, beam.pinned] = np.abs(np.diag(K)).max()
    return scipy.linalg.cho_factor(K)


@lru_cache(maxsize=4)
def _moment_influence(beam: Beam) -> np.ndarray:
    import scipy.linalg  # here: a batched run on the sine basis needs no SciPy

    return _readonly(beam.moment_matrix() @ scipy.linalg.cho_solve(
        beam.stiffness_factor, np.eye(beam.n_unknowns)))


@lru_cache(maxsize=4)
def _reaction_influence(beam: Beam) -> np.ndarray:
    N, dx, lay = beam.elements, beam.dx_m, beam.layout
    if beam.is_simple:  # the lever rule, which the hinged span's equilibrium keeps exactly
        x = np.arange(N + 1) * dx
        return _readonly(np.stack([1 - x / beam.span_m, x / beam.span_m]))
    import scipy.linalg  # here: a batched run on the sine basis needs no SciPy

    loads = np.zeros((beam.n_unknowns, N + 1))
    moving = np.flatnonzero(beam.moving_nodes)
    loads[moving - lay.first, moving] = -1 / dx
    y = scipy.linalg.cho_solve(beam.stiffness_factor, loads)          # (n, N + 1)
    _, E, rows = beam._operator
    forces = rows @ (E @ y) * dx                                       # (N + 3, N + 1)
    out = np.zeros((len(beam.support_nodes), N + 1))
    for s, (node, k) in enumerate(zip(beam.support_nodes, beam.support_stiffnesses,
                                      strict=True)):
        if k < math.inf:
            out[s] = -k * y[node - lay.first]
        else:
            out[s] = forces[node + 1]
            out[s, node] += 1.0
    return _readonly(out)


@lru_cache(maxsize=4)
def _energy_operator(beam: Beam):
    springs = {node: k for node, k in zip(beam.support_nodes, beam.support_stiffnesses,
                                          strict=True) if k < math.inf}
    return tuple(_readonly(a) for a in beam_operator.energy_stiffness(
        beam.layout, beam.dx_m, beam.rigidity_at_nodes, springs,
        tuple(float(k) for k in beam.end_rotational_stiffness_n_m_rad)))


@lru_cache(maxsize=4)
def _beam_modes(beam: Beam) -> tuple[np.ndarray, np.ndarray]:
    """Modal stiffness k_j (ascending) and shapes Φ (n × modes) with Φᵀ diag(m) Φ = μ I and
    Φᵀ K Φ = diag(k_j), μ = ``mass_per_length_kg_m``, zero on pinned unknowns: the sine basis
    and its symbol on the simple beam, else the generalised eigenproblem K φ = ω² diag(m) φ of
    the free unknowns (each shape's largest entry positive). Computed once per beam."""
    if beam.is_simple:
        n = np.arange(1, beam.elements)
        shapes = np.sqrt(2 / beam.elements) * np.sin(np.pi * np.outer(n, n) / beam.elements)
        symbol = _symbol(*BEAM_STENCILS[beam.stencil])(np.pi * n / beam.elements)
        return (_readonly(beam.flexural_rigidity_n_m2 / beam.dx_m ** 4 * symbol),
                _readonly(shapes))
    import scipy.linalg  # here: a batched run on the sine basis needs no SciPy

    free = ~beam.pinned
    scale = 1 / np.sqrt(beam.mass_vector_kg_m[free])
    K = beam.stiffness_matrix()[np.ix_(free, free)] * scale[:, None] * scale[None, :]
    omega2, vectors = scipy.linalg.eigh(K)
    shapes = np.zeros((beam.n_unknowns, len(omega2)))
    shapes[free] = np.sqrt(beam.mass_per_length_kg_m) * scale[:, None] * vectors
    largest = shapes[np.argmax(np.abs(shapes), axis=0), np.arange(len(omega2))]
    shapes *= np.where(largest < 0, -1.0, 1.0)
    return _readonly(beam.mass_per_length_kg_m * omega2), _readonly(shapes)


PRESETS = {
    "paper-15": Beam(15.0, 3.5e10, 0.5273, 28125.0, elements=200),
    "paper-25": Beam(25.0, 3.5e10, 1.3901, 18358.0, elements=200),
    "paper-35": Beam(35.0, 3.5e10, 3.4162, 21752.0, elements=300),
    "paper-70": Beam(70.0, 3.5e10, 19.5313, 31250.0, elements=300),
    "two-span-25": Beam(50.0, 3.5e10, 1.3901, 18358.0, elements=400, moment_stencil=3,
                        spans_m=(25.0, 25.0)),
    "three-span-20-25-20": Beam(65.0, 3.5e10, 1.3901, 18358.0, elements=520, moment_stencil=3,
                                spans_m=(20.0, 25.0, 20.0)),
}
"""The paper's bridges (Tables 2–3, DESIGN §2): E = 3.5e10 Pa, ξ = 0.03, mass damping; and
two continuous ones with paper-25's section, mass and 8 elements per metre, rigid supports,
mass damping on their FD fundamental, and the 3-point moment stencil (eq 28): the 5-point one
reads the kink of the deflection over a support as curvature, R Δx/12 of hogging too much."""


def beam_from_preset(name: str, **overrides) -> Beam:
    """A paper bridge, with any Beam field replaced (validated like a new Beam)."""
    if name not in PRESETS:
        raise InputError("preset", name, f"one of the presets {sorted(PRESETS)}")
    fields = {field.name for field in dataclasses.fields(Beam)}
    require_keys(name, overrides, fields)
    return dataclasses.replace(PRESETS[name], **overrides)
