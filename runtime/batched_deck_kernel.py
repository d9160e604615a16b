"""The batched deck's evaluations (``batched_deck``) compiled with Numba: the integrated modes
at the axles on any deck (``Deck.at_points``), and on the simple span (``SineDeck``) the
largest downward deflection, |acceleration| and moment over the nodes of each (step, scenario)
row that the maxima search evaluates exactly (``batched._Recorder``), without the (rows ×
nodes) temporaries of the NumPy path.

The interpolation and the static fields are the NumPy path's arithmetic in its order (the
running sums of ``SineDeck.running_moment``), so they round the same way; the modal fields
Σ_j c_j S_j are summed mode by mode and agree with NumPy's to rounding. Forces in N, moments in
N·m, deflections EI times m (``deflection_scale`` divides), SI units.
"""

from __future__ import annotations

import numba
import numpy as np

from .bridge import SUPPORT_ROUNDING

compiled = numba.njit(cache=True, nogil=True)
"""Compiled once and cached on disk; IEEE arithmetic in the order written."""
inlined = numba.njit(cache=True, nogil=True, inline="always")
"""The small helpers, inlined where they are called."""


@inlined
def element_at(x, span, dx, elements, margin):
    """``Beam.element_at`` of one point: its element's left node n, ξ = (x − x_n)/Δx and
    whether x is on [0, L] to ``margin`` (off it n = 0 and ξ = 0)."""
    inside = x >= -margin and x <= span + margin
    scaled = min(max(x, 0.0), span) / dx if inside else 0.0
    node = min(max(np.floor(scaled), 0.0), elements - 1)
    return int(node), scaled - node, inside


def at_points(deck, x_m: np.ndarray, slopes: bool, curvatures: bool = False):
    """``Deck.at_points``: ψ_j (..., J) of the integrated modes at points x, their slopes
    dψ_j/dx (1/m) with ``slopes`` and the curvature table's values with ``curvatures`` (else
    None), linear between nodes, zero off the deck."""
    beam = deck.beam
    margin = SUPPORT_ROUNDING * beam.span_m
    points = np.ascontiguousarray(x_m).ravel()
    psi, rise = _interpolated(points, deck.interpolation, beam.span_m, beam.dx_m,
                              beam.elements, margin)
    kappa = (_interpolated(points, deck.curvature_interpolation, beam.span_m, beam.dx_m,
                           beam.elements, margin)[0].reshape(*x_m.shape, -1)
             if curvatures else None)
    shape = (*x_m.shape, deck.modes)
    return (psi.reshape(shape), (rise / beam.dx_m).reshape(shape) if slopes else None, kappa)


@compiled
def positions(t, b, front0, speed0, accel, offset, sign, span):
    """``batched._Stack.positions_m`` of rows of (time t (s), scenario b): every axle's x (m)
    from its vehicle's front-axle travel x0 + v t + a t²/2 less its offset, along its travel
    (sign ±1) on a span L (B,); in the NumPy path's order. (rows, A)."""
    rows, A = len(t), front0.shape[1]
    x = np.empty((rows, A))
    for row in range(rows):
        k, time = b[row], t[row]
        for a in range(A):
            front = front0[k, a] + speed0[k, a] * time
            front = front + 0.5 * accel[k, a] * time * time
            x[row, a] = (1 - sign[k, a]) / 2 * span[k] + sign[k, a] * (front - offset[k, a])
    return x


@compiled
def point_weights(x, moves, first, last, unknowns, span, dx, elements, margin):
    """``Beam.point_weights`` of points x (rows, A): the unknown i left of each and the
    weights on i and i + 1, a node that does not move (``moves`` (N + 1,) False) carrying
    none; zero off [0, L] to ``margin``. (rows, A) each."""
    rows, A = x.shape
    index, left, right = np.empty((rows, A), np.int64), np.empty((rows, A)), np.empty((rows, A))
    for row in range(rows):
        for a in range(A):
            node, xi, inside = element_at(x[row, a], span, dx, elements, margin)
            w_node = 1 - xi if inside and moves[node] else 0.0
            w_next = xi if inside and moves[node + 1] else 0.0
            index[row, a] = min(max(node - first, 0), unknowns - 2)
            if node < first:
                left[row, a], right[row, a] = w_next, 0.0
            elif node + 1 > last:
                left[row, a], right[row, a] = 0.0, w_node
            else:
                left[row, a], right[row, a] = w_node, w_next
    return index, left, right


@compiled
def _interpolated(x, table, span, dx, elements, margin):
    """Each point's row of an interpolation table (``Deck._interpolation``: values at the
    element's left node, then their rise to the right one; row ``elements`` zero, for points
    off the deck) at ξ: the values and the rises, (points, J) each."""
    J = table.shape[1] // 2
    value, rise = np.empty((len(x), J)), np.empty((len(x), J))
    for k in range(len(x)):
        node, xi, inside = element_at(x[k], span, dx, elements, margin)
        row = node if inside else elements
        for j in range(J):
            rise[k, j] = table[row, J + j]
            value[k, j] = rise[k, j] * xi + table[row, j]
    return value, rise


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


@compiled
def loaded_maxima(coordinates, i, wl, wr, loads, shapes, x, span, local, field_bound):
    """``SineDeck.loaded_maxima`` row by row: at the loaded unknowns, sorted along the span
    (``static_moment_at_loads``, its running sums in the same order), under K load sets
    (rows, A, K), the first the tyre forces: the dynamic moment's largest value and its
    unknown, an upper bound of it over every unknown, and each other set's static maximum (at
    least 0); (rows, 1) each, (rows, 1, K − 1)."""
    rows, A, K = loads.shape
    P = 2 * A
    value, node = np.empty((rows, 1)), np.empty((rows, 1), np.int64)
    upper, statics = np.empty((rows, 1)), np.empty((rows, 1, K - 1))
    key, nodes = np.empty(P, np.int64), np.empty(P, np.int64)
    w, load, arm, moment = (np.empty((P, K)), np.empty((P, K)), np.empty((P, K)),
                            np.empty((P, K)))
    for row in range(rows):
        for a in range(A):  # the loaded unknowns, then their order: sorted by node, then order
            key[a], key[A + a] = i[row, a] * P + a, (i[row, a] + 1) * P + A + a
        key.sort()
        for p in range(P):
            nodes[p], source = key[p] // P, key[p] % P
            axle, weight = (source, wl[row, source]) if source < A else (source - A,
                                                                          wr[row, source - A])
            for k in range(K):
                w[p, k] = weight * loads[row, axle, k]
        for k in range(K):
            loads_sum, arms_sum = 0.0, 0.0
            for p in range(P):
                loads_sum += w[p, k]
                arms_sum += x[nodes[p]] * w[p, k]
                load[p, k], arm[p, k] = loads_sum, arms_sum
            for p in range(P):
                moment[p, k] = x[nodes[p]] * (load[P - 1, k] - arm[P - 1, k] / span
                                              - load[p, k]) + arm[p, k]
        if local:  # c Δx times the whole force on the node (axles may share one)
            start = 0
            for p in range(P):
                if p > 0 and nodes[p] != nodes[p - 1]:
                    start = p
                end = p
                while end + 1 < P and nodes[end + 1] == nodes[p]:
                    end += 1
                for k in range(K):
                    moment[p, k] += local * (load[end, k] - (load[start, k] - w[start, k]))
        best, where, static_top = -np.inf, 0, -np.inf
        for p in range(P):
            y = _modal(coordinates[row], shapes, nodes[p]) + moment[p, 0]
            if y > best:
                best, where = y, nodes[p]
            static_top = max(static_top, moment[p, 0])
        pressing, dynamic = 0.0, 0.0
        for a in range(A):
            pressing += abs(loads[row, a, 0])
        for j in range(len(coordinates[row])):
            dynamic += abs(coordinates[row, j])
        value[row, 0], node[row, 0] = best, where
        upper[row, 0] = max(static_top, 0.0) + local * pressing + field_bound * dynamic
        for k in range(1, K):
            top = -np.inf
            for p in range(P):
                top = max(top, moment[p, k])
            statics[row, 0, k - 1] = max(top, 0.0)
    return value, node, upper, statics


def sweep_bounds(deck, x, weights, loads, sets, peaks, modal, acceleration, factors, scale,
                 inertia):
    """``row_bounds`` of the (S, B) rows of a chunk of steps, shaped (S, B, ·) as the NumPy
    path's: the moment bounds (S, B, sets), the deflection and |acceleration| bounds (S, B)
    and the reactions (S, B, supports) of the tyre forces with the deck's inertia and of the
    static loads; ``peaks`` (2, S, B) or None."""
    beam = deck.beam
    S, B = x.shape[:2]

    def rows(a):
        return np.ascontiguousarray(a).reshape(S * B, *a.shape[2:])

    out = row_bounds(rows(x), *(rows(w) for w in weights), rows(loads), sets,
                     np.zeros((2, 0)) if peaks is None else
                     np.ascontiguousarray(peaks).reshape(2, S * B),
                     rows(modal), rows(acceleration), factors, scale, inertia, deck.peaks,
                     deck.reaction_shapes, beam.reaction_influence, beam.span_m, beam.dx_m,
                     beam.elements, SUPPORT_ROUNDING * beam.span_m, deck.local,
                     deck.field_bound)
    return tuple(part.reshape(S, B, *part.shape[1:]) for part in out)


@compiled
def row_bounds(x, i, wl, wr, loads, sets, peaks, modal, acceleration, factors, scale, inertia,
               heights, reaction_shapes, reactions, span, dx, elements, margin, local,
               field_bound):
    """The cheap bounds of each (step, scenario) row of the maxima search on the simple span
    (``_Recorder._bounds`` and ``_response_bounds`` without watched nodes), B scenarios to a
    step: per row the moment bound of each of the first ``sets`` load sets (rows, sets), the
    bounds of EI times the downward deflection of the tyre forces and of the static loads
    and of the |acceleration| (rows,) each, and the supports' reactions of the tyre forces
    with the deck's inertia and of the static loads (rows, supports) each.

    x, i, wl, wr (rows, A): the axles' positions and point weights; loads (rows, A, K): the
    tyre forces, the static loads, …; peaks (2, rows) the static peaks' bounds (0 × 0
    without); modal, acceleration (rows, J); per scenario factors (B, J) (the moment
    factors m), scale (B,) (EI) and inertia (B,) (μΔx); heights (n,) the deflection peaks h
    per unknown (``Deck.peaks``); reaction_shapes (J, supports) and reactions (supports,
    N + 1) (``Beam.reaction_influence``)."""
    rows, A = x.shape
    B, J, H = len(scale), modal.shape[1], reactions.shape[0]
    with_peaks = peaks.shape[1] == rows
    upper = np.empty((rows, sets))
    dynamic, static, moving = np.empty(rows), np.empty(rows), np.empty(rows)
    dynamic_reactions, static_reactions = np.empty((rows, H)), np.empty((rows, H))
    own, lefts, rights, nodes = np.empty(A), np.empty(A), np.empty(A), np.empty(A, np.int64)
    for row in range(rows):
        b = row % B
        for a in range(A):
            on = x[row, a] >= 0 and x[row, a] <= span
            own[a] = x[row, a] * (span - x[row, a]) / span + local if on else 0.0
        # moments (SineDeck.static_bound, with the peaks; moment_bound on the tyre forces)
        for k in range(sets):
            total = 0.0
            for a in range(A):
                total += own[a] * abs(loads[row, a, k])
            if with_peaks:
                spread = 0.0
                for a in range(A):
                    spread += own[a] * abs(loads[row, a, k] - loads[row, a, 1])
                total = min(total, peaks[0, row] + spread)
            upper[row, k] = total
        modal_sum, modal_scaled, accelerated = 0.0, 0.0, 0.0
        for j in range(J):
            modal_sum += abs(modal[row, j])
            modal_scaled += abs(modal[row, j] / factors[b, j])
            accelerated += abs(acceleration[row, j])
        upper[row, 0] += field_bound * modal_sum
        # deflections (Deck.deflection_bound, with the peaks), the |acceleration|
        at_static, at_dynamic, at_change = 0.0, 0.0, 0.0
        for a in range(A):
            h = wl[row, a] * heights[i[row, a]] + wr[row, a] * heights[i[row, a] + 1]
            at_static += abs(loads[row, a, 1]) * h
            at_dynamic += abs(loads[row, a, 0]) * h
            at_change += abs(loads[row, a, 0] - loads[row, a, 1]) * h
        if with_peaks:
            at_static = min(at_static, peaks[1, row])
            at_dynamic = min(at_dynamic, peaks[1, row] + at_change)
        dynamic[row] = at_dynamic / scale[b] + field_bound * modal_scaled
        static[row] = at_static / scale[b]
        moving[row] = field_bound * accelerated
        # reactions (Beam.reaction_weights): each axle placed once, then every support
        for a in range(A):
            nodes[a], xi, inside = element_at(x[row, a], span, dx, elements, margin)
            lefts[a], rights[a] = (1 - xi, xi) if inside else (0.0, 0.0)
        for s in range(H):
            deck_inertia = 0.0
            for j in range(J):
                deck_inertia += acceleration[row, j] * reaction_shapes[j, s]
            by_forces, by_loads = 0.0, 0.0
            for a in range(A):
                weight = lefts[a] * reactions[s, nodes[a]] + rights[a] * reactions[s, nodes[a] + 1]
                by_forces += weight * loads[row, a, 0]
                by_loads += weight * loads[row, a, 1]
            dynamic_reactions[row, s] = by_forces + inertia[b] * deck_inertia
            static_reactions[row, s] = by_loads
    return upper, dynamic, static, moving, dynamic_reactions, static_reactions
