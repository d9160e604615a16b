"""The simple span's exact fields (``batched_deck.SineDeck``) compiled with Numba, row by row:
the largest downward deflection, |acceleration| and moment over the nodes of each (step,
scenario) row that the maxima search evaluates exactly (``batched._Recorder``), without the
(rows × nodes) temporaries of the NumPy path.

The static fields are the NumPy path's running sums in its order (``SineDeck.running_moment``),
so they round the same way; the modal fields Σ_j c_j S_j are summed mode by mode and agree with
NumPy's to rounding. Forces in N, moments in N·m, deflections EI times m (``deflection_scale``
divides), SI units.
"""

from __future__ import annotations

import numba
import numpy as np

compiled = numba.njit(cache=True, nogil=True)
"""Compiled once and cached on disk; IEEE arithmetic in the order written."""


@compiled
def _nodal(i, wl, wr, forces, out):
    """``SineDeck.nodal_forces`` of one row: each force spread on unknowns i and i + 1, the
    left shares first, as ``numpy.bincount`` adds them."""
    out[:] = 0.0
    for a in range(len(forces)):
        out[i[a]] += forces[a] * wl[a]
    for a in range(len(forces)):
        out[i[a] + 1] += forces[a] * wr[a]


@compiled
def _running_moment(nodal, x, span, below, load_below, out):
    """``SineDeck.running_moment`` of one row, its running sums in the same order
    (``below`` and ``load_below`` scratch)."""
    n = len(nodal)
    arms, loads = 0.0, 0.0
    for p in range(n):
        arm = x[p] * nodal[p]
        arms += arm
        loads += nodal[p]
        below[p], load_below[p] = arms - arm, loads - nodal[p]
    total = load_below[n - 1] + nodal[n - 1]
    total_arm = below[n - 1] + x[n - 1] * nodal[n - 1]
    for p in range(n):
        out[p] = below[p] + x[p] * (total - load_below[p] - total_arm / span)


@compiled
def _modal(coefficients, shapes, p):
    """Σ_j c_j S_j at unknown p."""
    total = 0.0
    for j in range(len(coefficients)):
        total += coefficients[j] * shapes[p, j]
    return total


@compiled
def deflection_maxima(i, wl, wr, forces, dynamic, scale, shapes, x, span, dx):
    """Per row the largest of Δx Γ(Γ F)/scale − Σ_j d_j S_j over the unknowns (the static
    deflection of the forces (rows, A) at the points (i, wl, wr), scale the row's EI, less the
    modes' dynamic part d (rows, J)) and its unknown, the first on a tie."""
    rows, n = len(forces), len(x)
    value, node = np.empty(rows), np.empty(rows, np.int64)
    nodal, moment, field = np.empty(n), np.empty(n), np.empty(n)
    below, load_below = np.empty(n), np.empty(n)
    for row in range(rows):
        _nodal(i[row], wl[row], wr[row], forces[row], nodal)
        _running_moment(nodal, x, span, below, load_below, moment)
        _running_moment(moment, x, span, below, load_below, field)
        best, where = -np.inf, 0
        for p in range(n):
            y = dx * field[p] / scale[row] - _modal(dynamic[row], shapes, p)
            if y > best:
                best, where = y, p
        value[row], node[row] = best, where
    return value, node


@compiled
def modal_maxima(coefficients, shapes):
    """Per row the largest |Σ_j c_j S_j| over the unknowns and its unknown, the first on a
    tie: coefficients (rows, J)."""
    rows, n = len(coefficients), len(shapes)
    value, node = np.empty(rows), np.empty(rows, np.int64)
    for row in range(rows):
        best, where = -np.inf, 0
        for p in range(n):
            y = abs(_modal(coefficients[row], shapes, p))
            if y > best:
                best, where = y, p
        value[row], node[row] = best, where
    return value, node


@compiled
def moment_maxima(coordinates, i, wl, wr, forces, shapes, x, span, local, starts, stops):
    """Per row and span the largest moment Σ_j r_j S_j + Γ F + c Δx F (``SineDeck
    .moment_field``) over the span's unknowns [starts, stops) and its unknown, the first on a
    tie: (rows, R) each."""
    rows, n, spans = len(forces), len(x), len(starts)
    value, node = np.empty((rows, spans)), np.empty((rows, spans), np.int64)
    nodal, moment = np.empty(n), np.empty(n)
    below, load_below = np.empty(n), np.empty(n)
    for row in range(rows):
        _nodal(i[row], wl[row], wr[row], forces[row], nodal)
        _running_moment(nodal, x, span, below, load_below, moment)
        for r in range(spans):
            best, where = -np.inf, starts[r]
            for p in range(starts[r], stops[r]):
                y = _modal(coordinates[row], shapes, p) + (moment[p] + local * nodal[p])
                if y > best:
                    best, where = y, p
            value[row, r], node[row, r] = best, where
    return value, node
