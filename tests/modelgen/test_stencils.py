"""Stencils of eqs 16, 17, 28, 29: exact weights, measured orders, hinged ghosts, sine symbol."""

import mpmath
import numpy as np
import pytest
import sympy
from sympy import Rational as R
from vbigen.modelgen.errors import InputError
from vbigen.modelgen.stencils import (
    BEAM_STENCILS,
    MOMENT_STENCILS,
    THETA,
    central_weights,
    hinged_ghost,
    offsets,
    sine_symbol,
    sine_symbol_half_angle,
    truncation_order,
)

PAPER = {
    (4, 5): (1, -4, 6, -4, 1),                                           # eq 16
    (4, 7): (R(-1, 6), 2, R(-13, 2), R(28, 3), R(-13, 2), 2, R(-1, 6)),  # eq 17
    (2, 3): (1, -2, 1),                                                  # eq 28
    (2, 5): tuple(R(w, 12) for w in (-1, 16, -30, 16, -1)),              # eq 29
}


@pytest.mark.parametrize("stencil", sorted(PAPER))
def test_weights_equal_the_paper_exactly(stencil):
    weights = central_weights(*stencil)
    assert all(isinstance(w, sympy.Rational) for w in weights)
    assert weights == tuple(sympy.Rational(w) for w in PAPER[stencil])


def test_named_stencils_are_the_papers():
    assert set(BEAM_STENCILS.values()) | set(MOMENT_STENCILS.values()) == set(PAPER)


@pytest.mark.parametrize("stencil, order", [((4, 5), 2), ((4, 7), 4), ((2, 3), 2), ((2, 5), 4),
                                            ((1, 3), 2), ((3, 5), 2)])
def test_truncation_order(stencil, order):
    assert truncation_order(*stencil) == order


@pytest.mark.parametrize("stencil", sorted(PAPER))
@pytest.mark.parametrize("function", ["sin", "exp"])
def test_measured_order_on_smooth_functions(stencil, function):
    """Slope of log|error| against log Δx, in 40-digit arithmetic so round-off stays out."""
    derivative, points = stencil
    f = {"sin": mpmath.sin, "exp": mpmath.exp}[function]
    with mpmath.workdps(40):
        weights = [mpmath.mpf(w.p) / w.q for w in central_weights(*stencil)]
        x0 = mpmath.mpf("0.7")
        exact = mpmath.diff(f, x0, derivative)
        steps = [mpmath.mpf(2) ** -k / 100 for k in range(4)]
        errors = [abs(sum(w * f(x0 + k * h) for k, w in zip(offsets(points), weights, strict=True))
                      / h ** derivative - exact) for h in steps]
        slope = np.polyfit([float(mpmath.log(h)) for h in steps],
                           [float(mpmath.log(e)) for e in errors], 1)[0]
    print(f"{stencil} on {function}: measured order {slope:.4f}")
    assert abs(slope - truncation_order(*stencil)) <= 0.15


def test_hinged_ghost_is_the_odd_reflection_at_both_ends():
    n = 10
    assert [hinged_ghost(i, n) for i in range(n + 1)] == [(1, i) for i in range(n + 1)]
    for i in range(1, 4):
        assert hinged_ghost(-i, n) == (-1, i)            # y(-x) = -y(x)
        assert hinged_ghost(n + i, n) == (-1, n - i)     # y(L + x) = -y(L - x)
    assert hinged_ghost(2 * n + 3, n) == (1, 3)          # odd about both ends: 2L-periodic


def test_hinged_ghost_agrees_with_an_odd_periodic_function():
    n = 7
    values = np.sin(np.pi * 3 * np.arange(n + 1) / n)    # a mode shape: odd about 0 and N
    for index in range(-2 * n, 3 * n):
        sign, image = hinged_ghost(index, n)
        assert sign * values[image] == pytest.approx(np.sin(np.pi * 3 * index / n), abs=1e-12)


@pytest.mark.parametrize("stencil", sorted(PAPER))
def test_half_angle_form_is_the_same_symbol(stencil):
    weights = central_weights(*stencil)
    difference = sine_symbol(weights) - sine_symbol_half_angle(weights)
    assert sympy.simplify(difference.rewrite(sympy.exp)) == 0


def test_half_angle_form_of_eq_16_is_16_sin4():
    assert sine_symbol_half_angle(central_weights(4, 5)) == 16 * sympy.sin(THETA / 2) ** 4


@pytest.mark.parametrize("stencil", sorted(PAPER))
def test_sine_symbol_gives_the_eigenvalues_of_the_hinged_operator(stencil):
    """Fold the stencil by hinged_ghost into a matrix; its spectrum is sine_symbol(jπ/N)."""
    n = 12
    weights = central_weights(*stencil)
    matrix = np.zeros((n - 1, n - 1))
    for node in range(1, n):
        for k, w in zip(offsets(stencil[1]), weights, strict=True):
            sign, image = hinged_ghost(node + k, n)
            if 0 < image < n:
                matrix[node - 1, image - 1] += sign * float(w)
    symbol = sympy.lambdify(THETA, sine_symbol(weights), "numpy")
    predicted = symbol(np.pi * np.arange(1, n) / n)
    np.testing.assert_allclose(np.sort(np.linalg.eigvalsh(matrix)), np.sort(predicted),
                               rtol=1e-10, atol=1e-12 * np.max(np.abs(predicted)))
    shape = np.sin(np.pi * 5 * np.arange(1, n) / n)
    np.testing.assert_allclose(matrix @ shape, predicted[4] * shape, atol=1e-12)


@pytest.mark.parametrize("derivative, points, field", [
    (4, 4, "points"), (2, 1, "points"), (5, 5, "derivative"), (6, 5, "derivative"),
    (0, 3, "derivative"), (2.0, 5, "derivative"), (2, 5.0, "points"),
])
def test_invalid_stencils_are_refused(derivative, points, field):
    with pytest.raises(InputError) as refusal:
        central_weights(derivative, points)
    assert refusal.value.field == field
    assert repr(derivative if field == "derivative" else points) in str(refusal.value)


def test_asymmetric_weights_have_no_sine_symbol():
    with pytest.raises(InputError, match="weights"):
        sine_symbol(central_weights(1, 3))


def test_hinged_ghost_refuses_a_beam_without_elements():
    with pytest.raises(InputError, match="n_elements = 0"):
        hinged_ghost(1, 0)


def test_generated_stencil_module_is_current_and_exact():
    """The committed generated/fd_stencils.py is what the generator renders now, and its float
    weights are the nearest doubles of the exact rational weights."""
    from pathlib import Path

    from vbigen.generated import fd_stencils
    from vbigen.modelgen.ir import stencil_irs
    from vbigen.modelgen.render import render_stencils

    committed = Path(__file__).parents[2] / "generated" / "fd_stencils.py"
    assert committed.read_text() == render_stencils(stencil_irs()), \
        "generated/fd_stencils.py is stale: run `vbigen generate --builtins`"
    for (d, p), weights in fd_stencils.WEIGHTS.items():
        assert weights == tuple(float(w) for w in central_weights(d, p))
        assert fd_stencils.ORDER[(d, p)] == truncation_order(d, p)
