"""The bridge: a hinged Euler–Bernoulli beam discretised by central finite differences.

Eq 8 on N elements of length Δx, unknowns y_1..y_{N-1} at the interior nodes (y upward positive):

    μ ÿ + C ẏ + K y = f,   K = EI D4 / Δx⁴,

with D4 the stencil of eq 16 or 17 and the hinged ends (y = y'' = 0) imposed by odd reflection
(ghost nodes, DESIGN §3), f the nodal load intensities (N/m, upward positive) and C the damping
of eq 8–9 or one of its alternatives. Odd reflection makes K diagonal in the discrete sine basis,
so stiffness, frequencies and damping are also given mode by mode.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import cached_property, lru_cache
from numbers import Integral

import numpy as np
import scipy.linalg

from ..generated import fd_stencils
from ..modelgen.errors import InputError, require_keys, require_number
from ..modelgen.stencils import BEAM_STENCILS, MOMENT_STENCILS, hinged_ghost, offsets
from .limits import MAX_ELEMENTS

DAMPING_MODELS = ("mass", "modal", "rayleigh", "none")
"""Eq 8–9's mass-proportional 2μξω_1 (the paper), ξ in every mode, Rayleigh, undamped."""


SUPPORT_ROUNDING = 1e-9
"""A point within this fraction of the span of a support is on the span: positions x0 + vt +
at²/2 round to about 1e-15 L, and an adaptive grid puts a step at the instant an axle
reaches a support, where rounding alone would decide whether its load counts in the
reactions, or which side of a deck-only road profile's step at the support it sees."""


def on_span(x_m: np.ndarray, span_m: float) -> np.ndarray:
    """Whether each axle position is on the span, 0 ≤ x ≤ L (to SUPPORT_ROUNDING)."""
    margin = SUPPORT_ROUNDING * span_m
    return (x_m >= -margin) & (x_m <= span_m + margin)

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
class Beam:
    """Simply supported prismatic beam of eq 8 and its finite-difference model (section 4)."""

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

    # -- geometry -----------------------------------------------------------------------------

    @property
    def flexural_rigidity_n_m2(self) -> float:
        """EI (N·m²)."""
        return self.youngs_modulus_pa * self.inertia_m4

    @property
    def dx_m(self) -> float:
        """Element length Δx = L/N (m)."""
        return self.span_m / self.elements

    @cached_property
    def node_positions_m(self) -> np.ndarray:
        """Positions x_n = nΔx of the interior nodes n = 1..N-1, the unknowns (m)."""
        return _readonly(np.arange(1, self.elements) * self.dx_m)

    # -- stiffness and moment (eqs 16, 17, 28, 29) --------------------------------------------

    def stiffness_matrix(self) -> np.ndarray:
        """K = EI D4/Δx⁴, (N-1)×(N-1), symmetric positive definite (N/m², N/m per m)."""
        d4 = _hinged_difference_matrix(*BEAM_STENCILS[self.stencil], self.elements)
        return self.flexural_rigidity_n_m2 / self.dx_m ** 4 * d4

    def moment_matrix(self) -> np.ndarray:
        """Bending moment at the interior nodes, M = EI D2 y/Δx² (N·m per m of deflection).

        Sagging is positive: with y upward, a downward load bends the beam concave up
        (y < 0 with y'' > 0 at mid-span), and M = EI y'' > 0 there.
        """
        d2 = _hinged_difference_matrix(*MOMENT_STENCILS[self.moment_stencil], self.elements)
        return self.flexural_rigidity_n_m2 / self.dx_m ** 2 * d2

    def extreme_fibre_stress_pa(self, moment_n_m) -> np.ndarray:
        """σ = M (h/2)/I (eqs 25–27), sign of M: sagging puts the bottom fibre in tension."""
        if self.section_height_m is None:
            raise InputError("section_height_m", None, "a section height (m) to report stresses")
        return np.asarray(moment_n_m, float) * (self.section_height_m / 2) / self.inertia_m4

    # -- the sine basis -----------------------------------------------------------------------

    @cached_property
    def modal_shapes(self) -> np.ndarray:
        """Orthonormal DST-I matrix S, S[n-1, j-1] = sqrt(2/N) sin(jπn/N); SᵀKS is diagonal."""
        n = np.arange(1, self.elements)
        return _readonly(np.sqrt(2 / self.elements)
                         * np.sin(np.pi * np.outer(n, n) / self.elements))

    @cached_property
    def modal_stiffness_n_per_m2(self) -> np.ndarray:
        """k_j = EI Σ_k w_k cos(k jπ/N)/Δx⁴, j = 1..N-1: the eigenvalues of K (sine_symbol)."""
        theta = np.pi * np.arange(1, self.elements) / self.elements
        symbol = _symbol(*BEAM_STENCILS[self.stencil])(theta)
        return _readonly(self.flexural_rigidity_n_m2 / self.dx_m ** 4 * symbol)

    @cached_property
    def frequencies_rad_s(self) -> np.ndarray:
        """Natural circular frequencies of the FD beam, ω_j = sqrt(k_j/μ), j = 1..N-1."""
        return _readonly(np.sqrt(self.modal_stiffness_n_per_m2 / self.mass_per_length_kg_m))

    def exact_frequencies_rad_s(self, j) -> np.ndarray:
        """Eq 10: ω_j = (jπ/L)² sqrt(EI/μ) of the continuous beam."""
        j = np.asarray(j, float)
        return (j * np.pi / self.span_m) ** 2 \
            * np.sqrt(self.flexural_rigidity_n_m2 / self.mass_per_length_kg_m)

    # -- damping (eqs 8-9), diagonal in the sine basis ----------------------------------------

    @cached_property
    def modal_damping(self) -> np.ndarray:
        """c_j (N·s/m²) in μ q̈_j + c_j q̇_j + k_j q_j = load_j, by the chosen damping model.

        "mass": c_j = 2μξω_1 for every j, ω_1 from eq 10 (eq 8–9, ω_b = ξω_1), ratio ξω_1/ω_j;
        "modal": c_j = 2μξω_j; "rayleigh": c_j = αμ + βk_j with ratio ξ at FD modes 1 and 2;
        "none": c_j = 0.
        """
        mu, xi, omega = self.mass_per_length_kg_m, self.damping_ratio, self.frequencies_rad_s
        if self.damping == "mass":
            damping = np.full_like(omega, 2 * mu * xi * self.exact_frequencies_rad_s(1))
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
        """C = S diag(c_j) Sᵀ on the interior nodes (N·s/m²: load intensity per m/s)."""
        shapes = self.modal_shapes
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

    def _on_unknowns(self, node, w_node, w_next) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Weights on nodes n, n+1 as weights on unknowns i, i+1, dropping the supports."""
        first, last = node == 0, node == self.elements - 1
        index = np.clip(node - 1, 0, self.elements - 3)
        w_left = np.where(first, w_next, np.where(last, 0.0, w_node))
        w_right = np.where(first, 0.0, np.where(last, w_node, w_next))
        return index, w_left, w_right

    def point_weights(self, x_m) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Linear interpolation of interior unknowns at points: (i, w_i, w_{i+1}), vectorised.

        A point at x between nodes n and n+1 (ξ = (x - x_n)/Δx) has weights 1 - ξ and ξ on those
        nodes. Indices count interior unknowns (node n is unknown n-1) and are chosen so that i
        and i+1 are always unknowns; the weight of a support node (y = 0), and both weights of a
        point outside [0, L], are zero. The value at x is w_i y[i] + w_{i+1} y[i+1].
        """
        node, xi, on_span = self.element_at(x_m)
        return self._on_unknowns(node, np.where(on_span, 1 - xi, 0.0), np.where(on_span, xi, 0.0))

    def point_slope_weights(self, x_m) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """d/dx of point_weights, (i, w_i', w_{i+1}') in 1/m: the deck slope y' under a wheel.

        The slope of the interpolated deck is (y_{n+1} - y_n)/Δx, with y = 0 at a support node,
        as the convective rate v y' of the tyre force needs (DESIGN §5); zero off [0, L].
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
        load = np.zeros(self.elements - 1)
        np.add.at(load, index, -force * w_left / self.dx_m)
        np.add.at(load, index + 1, -force * w_right / self.dx_m)
        return load

    def deflection_at(self, y, x_m) -> np.ndarray:
        """Deflection (m, upward positive) at points x from interior values y[..., N-1]."""
        return _sample(y, self.point_weights(x_m))

    def slope_at(self, y, x_m) -> np.ndarray:
        """Deck slope y' (m/m) at points x from interior values y[..., N-1]."""
        return _sample(y, self.point_slope_weights(x_m))

    def static_deflection(self, x_m, force_n) -> np.ndarray:
        """Interior deflections y (m) solving K y = f for downward point forces (eq 1)."""
        return scipy.linalg.solve(self.stiffness_matrix(), self.load_vector(x_m, force_n),
                                  assume_a="pos")


PRESETS = {
    "paper-15": Beam(15.0, 3.5e10, 0.5273, 28125.0, elements=200),
    "paper-25": Beam(25.0, 3.5e10, 1.3901, 18358.0, elements=200),
    "paper-35": Beam(35.0, 3.5e10, 3.4162, 21752.0, elements=300),
    "paper-70": Beam(70.0, 3.5e10, 19.5313, 31250.0, elements=300),
}
"""The paper's bridges (Tables 2–3, DESIGN §2): E = 3.5e10 Pa, ξ = 0.03, mass damping."""


def beam_from_preset(name: str, **overrides) -> Beam:
    """A paper bridge, with any Beam field replaced (validated like a new Beam)."""
    if name not in PRESETS:
        raise InputError("preset", name, f"one of the presets {sorted(PRESETS)}")
    fields = {field.name for field in dataclasses.fields(Beam)}
    require_keys(name, overrides, fields)
    return dataclasses.replace(PRESETS[name], **overrides)
