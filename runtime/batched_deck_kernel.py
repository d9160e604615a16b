"""The batched deck's evaluations (``batched_deck``) compiled with Numba: on any deck the axles'
positions and point weights (``batched._Stack.positions_m``, ``Beam.point_weights``) and the
integrated modes at them (``Deck.at_points``); on the simple span (``SineDeck``) the maxima
search's pass over every (step, scenario) row (its bounds, ``sweep``) and the largest downward
deflection, |acceleration| and moment over the nodes of each row it evaluates exactly
(``batched._Recorder``), without the (rows × nodes) temporaries of the NumPy path.

The positions, weights, interpolation and static fields are the NumPy path's arithmetic in its
order (the running sums of ``SineDeck.running_moment``), unfused, so they round the same way:
the element an axle is on decides its slope and curvature, so its x must be NumPy's to the
bit. They are entered from Python: a function the fused step calls is compiled with the
step's flags, so the step inlines only ``table_row``, whose operations fusion cannot change.
The modal fields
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


@inlined
def table_row(x, span, dx, elements, margin):
    """A point's row of an interpolation table (``Deck._interpolation``: its element's left
    node, or ``elements``, a row of zeros, off the deck) and ξ."""
    node, xi, inside = element_at(x, span, dx, elements, margin)
    return (node if inside else elements), xi


def geometry(beam) -> tuple:
    """The deck's (span, Δx (m), elements, the support rounding margin (m)) as the compiled
    placement of a point (``element_at``) reads them."""
    return beam.span_m, beam.dx_m, beam.elements, SUPPORT_ROUNDING * beam.span_m


def layout(beam) -> tuple:
    """(moving nodes (N + 1,), first and last unknown node, unknowns) as ``_weights_at``
    reads them (``Beam.point_weights``)."""
    lay = beam.layout
    return beam.moving_nodes, lay.first, lay.last, lay.n


def weights_of(beam, x_m: np.ndarray) -> tuple:
    """``Beam.point_weights`` of points x (..., A): (i, w_i, w_{i+1}), each (..., A)."""
    points = np.ascontiguousarray(x_m).reshape(-1, x_m.shape[-1])
    weights = point_weights(points, *layout(beam), *geometry(beam))
    return tuple(w.reshape(x_m.shape) for w in weights)


def at_points(deck, x_m: np.ndarray, slopes: bool, curvatures: bool = False):
    """``Deck.at_points``: ψ_j (..., J) of the integrated modes at points x, their slopes
    dψ_j/dx (1/m) with ``slopes`` and the curvature table's values with ``curvatures`` (else
    None), linear between nodes, zero off the deck."""
    beam = deck.beam
    points = np.ascontiguousarray(x_m).ravel()
    psi, rise = _interpolated(points, deck.interpolation, *geometry(beam))
    kappa = (_interpolated(points, deck.curvature_interpolation, *geometry(beam))[0]
             .reshape(*x_m.shape, -1) if curvatures else None)
    shape = (*x_m.shape, deck.modes)
    return (psi.reshape(shape), (rise / beam.dx_m).reshape(shape) if slopes else None, kappa)


@inlined
def _position(t, k, a, front0, speed0, accel, offset, sign, span):
    """Axle a's x (m) in scenario k at time t (s): its vehicle's front-axle travel
    x0 + v t + a t²/2 less its offset, along its travel (sign ±1) on a span L (B,); in the
    NumPy path's order (``batched._Stack.positions_m``)."""
    front = front0[k, a] + speed0[k, a] * t
    front = front + 0.5 * accel[k, a] * t * t
    return (1 - sign[k, a]) / 2 * span[k] + sign[k, a] * (front - offset[k, a])


@compiled
def positions(t, b, front0, speed0, accel, offset, sign, span):
    """``batched._Stack.positions_m`` of rows of (time t (s), scenario b): every axle's x (m),
    (rows, A)."""
    rows, A = len(t), front0.shape[1]
    x = np.empty((rows, A))
    for row in range(rows):
        for a in range(A):
            x[row, a] = _position(t[row], b[row], a, front0, speed0, accel, offset, sign, span)
    return x


@inlined
def _weights_at(x, moves, first, last, unknowns, span, dx, elements, margin):
    """``Beam.point_weights`` of one point x (m): the unknown i left of it and its weights on
    i and i + 1, a node that does not move (``moves`` (N + 1,) False) carrying none; zero off
    [0, L] to ``margin``."""
    node, xi, inside = element_at(x, span, dx, elements, margin)
    w_node = 1 - xi if inside and moves[node] else 0.0
    w_next = xi if inside and moves[node + 1] else 0.0
    index = min(max(node - first, 0), unknowns - 2)
    if node < first:
        return index, w_next, 0.0
    if node + 1 > last:
        return index, 0.0, w_node
    return index, w_node, w_next


@compiled
def point_weights(x, moves, first, last, unknowns, span, dx, elements, margin):
    """``Beam.point_weights`` of points x (rows, A): (rows, A) each."""
    rows, A = x.shape
    index, left, right = np.empty((rows, A), np.int64), np.empty((rows, A)), np.empty((rows, A))
    for row in range(rows):
        for a in range(A):
            index[row, a], left[row, a], right[row, a] = _weights_at(
                x[row, a], moves, first, last, unknowns, span, dx, elements, margin)
    return index, left, right


@compiled
def _interpolated(x, table, span, dx, elements, margin):
    """Each point's row of an interpolation table (``Deck._interpolation``: values at the
    element's left node, then their rise to the right one; row ``elements`` zero, for points
    off the deck) at ξ: the values and the rises, (points, J) each."""
    J = table.shape[1] // 2
    value, rise = np.empty((len(x), J)), np.empty((len(x), J))
    for k in range(len(x)):
        row, xi = table_row(x[k], span, dx, elements, margin)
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


def sweep(deck, times, steps, axles, forces, loads, first_only, sets, peaks, modal,
          acceleration, factors, scale, inertia):
    """The maxima search's pass over every step of every scenario on the simple span without
    watched nodes (``batched._Recorder._sweep``), in one call: per (step, scenario) the moment
    bounds of the first ``sets`` load sets (S + 1, B, sets; −inf once a scenario has ended),
    the bounds of the downward deflection, of the static loads' and of the |acceleration|
    (S + 1, B) each, and per scenario and support the largest |reaction|, reaction and static
    loads' reaction (B, supports) over its steps.

    ``times`` (B, S + 1) and ``steps`` (B,) the grids; ``axles`` (front0, speed0, accel,
    offset, sign, span) as in ``positions``; ``forces`` (S + 1, B, A) the recorded tyre forces
    and ``loads`` (B, A) the static ones, ``first_only`` (A,) the first vehicle's axles;
    ``peaks`` None or (per vehicle its front axle (V,), per vehicle and scenario its
    ``SineDeck.static_peaks`` (V, B) as an index into the breakpoints' and bounds' starts
    (G + 1,), the breakpoints and the bounds (2, ·) of every group side by side); ``modal``,
    ``acceleration`` (S + 1, B, J) the record; per scenario ``factors`` (B, J), ``scale`` (B,)
    and ``inertia`` (B,) μΔx."""
    beam = deck.beam
    if peaks is None:
        peaks = (np.zeros(0, np.int64), np.zeros((0, len(steps)), np.int64),
                 np.zeros(1, np.int64), np.zeros(0), np.zeros((2, 0)))
    return _sweep(times, steps, *axles, forces, loads, first_only, sets, *peaks, modal,
                  acceleration, factors, scale, inertia, deck.peaks, deck.reaction_shapes,
                  beam.reaction_influence, *geometry(beam), deck.local, deck.field_bound,
                  *layout(beam))


@compiled
def _sweep(times, steps, front0, speed0, accel, offset, sign, span_of, forces, P0, first_only,
           sets, fronts, group, starts, breaks, bounds, modal, acceleration, factors, scale,
           inertia, heights, reaction_shapes, reactions, span, dx, elements, margin, local,
           field_bound, moves, first, last, unknowns):
    """``sweep``'s pass, row by row (``_Recorder._bounds`` and ``_response_bounds`` without
    watched nodes): each row's x and point weights as ``positions`` and ``point_weights``,
    its load sets the tyre forces, the static loads and the first vehicle's alone."""
    S, B, A = forces.shape
    J, H, V = modal.shape[2], reactions.shape[0], len(fronts)
    upper = np.empty((S, B, sets))
    dynamic, static, moving = np.empty((S, B)), np.empty((S, B)), np.empty((S, B))
    shear, reaction = np.zeros((B, H)), np.full((B, H), -np.inf)
    static_reaction = np.full((B, H), -np.inf)
    loads, owns = np.empty((A, 3)), np.empty(A)
    x, index, wl, wr = np.empty(A), np.empty(A, np.int64), np.empty(A), np.empty(A)
    lefts, rights, nodes = np.empty(A), np.empty(A), np.empty(A, np.int64)
    for s in range(S):
        for b in range(B):
            t = times[b, s]
            for a in range(A):
                x[a] = _position(t, b, a, front0, speed0, accel, offset, sign, span_of)
                index[a], wl[a], wr[a] = _weights_at(x[a], moves, first, last, unknowns, span,
                                                     dx, elements, margin)
                loads[a, 0], loads[a, 1] = forces[s, b, a], P0[b, a]
                loads[a, 2] = P0[b, a] if first_only[a] else 0.0
            peak_moment, peak_deflection = 0.0, 0.0
            for v in range(V):  # SineDeck.peaks_at of each vehicle, summed
                axle = fronts[v]
                front = front0[b, axle] + speed0[b, axle] * t
                front = front + 0.5 * accel[b, axle] * t * t
                g = group[v, b]
                own = breaks[starts[g]:starts[g + 1]]
                k = np.searchsorted(own, front, side="right") - 1
                if k >= 0 and k < len(own) - 1:
                    peak_moment += bounds[0, starts[g] - g + k]
                    peak_deflection += bounds[1, starts[g] - g + k]
            if s > steps[b]:
                for k in range(sets):
                    upper[s, b, k] = -np.inf
                continue
            # moments (SineDeck.static_bound, with the static peaks; moment_bound on the tyre
            # forces)
            for a in range(A):
                owns[a] = (x[a] * (span - x[a]) / span + local if x[a] >= 0 and x[a] <= span
                           else 0.0)
            for k in range(sets):
                total, spread = 0.0, 0.0
                for a in range(A):
                    total += owns[a] * abs(loads[a, k])
                    spread += owns[a] * abs(loads[a, k] - loads[a, 1])
                upper[s, b, k] = min(total, peak_moment + spread) if V else total
            modal_sum, modal_scaled, accelerated = 0.0, 0.0, 0.0
            for j in range(J):
                modal_sum += abs(modal[s, b, j])
                modal_scaled += abs(modal[s, b, j] / factors[b, j])
                accelerated += abs(acceleration[s, b, j])
            upper[s, b, 0] += field_bound * modal_sum
            # deflections (Deck.deflection_bound, with the static peaks), the |acceleration|
            at_static, at_dynamic, at_change = 0.0, 0.0, 0.0
            for a in range(A):
                h = wl[a] * heights[index[a]] + wr[a] * heights[index[a] + 1]
                at_static += abs(loads[a, 1]) * h
                at_dynamic += abs(loads[a, 0]) * h
                at_change += abs(loads[a, 0] - loads[a, 1]) * h
            if V:
                at_static = min(at_static, peak_deflection)
                at_dynamic = min(at_dynamic, peak_deflection + at_change)
            dynamic[s, b] = at_dynamic / scale[b] + field_bound * modal_scaled
            static[s, b] = at_static / scale[b]
            moving[s, b] = field_bound * accelerated
            # reactions (Beam.reaction_weights) of the tyre forces with the deck's inertia
            # and of the static loads: each axle placed once, then every support
            for a in range(A):
                nodes[a], xi, inside = element_at(x[a], span, dx, elements, margin)
                lefts[a], rights[a] = (1 - xi, xi) if inside else (0.0, 0.0)
            for h in range(H):
                deck_inertia = 0.0
                for j in range(J):
                    deck_inertia += acceleration[s, b, j] * reaction_shapes[j, h]
                by_forces, by_loads = 0.0, 0.0
                for a in range(A):
                    weight = (lefts[a] * reactions[h, nodes[a]]
                              + rights[a] * reactions[h, nodes[a] + 1])
                    by_forces += weight * loads[a, 0]
                    by_loads += weight * loads[a, 1]
                forced = by_forces + inertia[b] * deck_inertia
                shear[b, h] = max(shear[b, h], abs(forced))
                reaction[b, h] = max(reaction[b, h], forced)
                static_reaction[b, h] = max(static_reaction[b, h], by_loads)
    return upper, dynamic, static, moving, shear, reaction, static_reaction
