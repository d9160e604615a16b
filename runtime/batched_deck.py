"""The deck as the batched solver sees it (DESIGN §6.3): the integrated modes at the axles, and
the moment and deflection fields whose maxima the recorder seeks, with cheap bounds of them.

One interface, ``Deck``, two implementations (``deck_for``):

- ``SineDeck``, the paper's uniform hinged span (``Beam.is_simple``): the discrete sine modes
  (DESIGN §3.4) and, with D4 = D2², the FD static moment under nodal forces F in closed form,
  M_p = Σ_q Γ(x_p, x_q) F_q + c Δx F_p with Γ = min(x_p, x_q)(L − max(x_p, x_q))/L, by running
  sums: linear between loaded nodes, so that its maxima lie there. Its kernels depend on the
  mesh alone (EI and μ scale them): a batch's scenarios may differ in every beam number.
- ``ModalDeck``, any other beam: the numerical modes Φ (Φᵀ diag(m) Φ = μ I), their moment
  shapes Ψ = M Φ (M the moment matrix), and the static moment influence G = M K⁻¹ and
  flexibility K⁻¹, dense, read at the loaded columns; bounds from their column maxima. A
  batch's scenarios share the whole beam.

Both take the modes above J statically (mode acceleration). With d_j = q_j − q_s,j the dynamic
part of integrated mode j (q_s,j = −p_j/k_j its static response to the modal load p_j),

    M = Ψ_J d_J + G f,      y = Φ_J d_J + K⁻¹ f                                          (MA)

for the nodal loads f of the tyre forces. With every mode, K⁻¹ = Φ diag(1/k) Φᵀ on the moving
unknowns gives Φ d + K⁻¹ f = Φ q: the reference's discrete model. The recorder keeps
r = m ⊙ d per step (``moment_factors``: the moment stencil's eigenvalues on the sine deck,
where Ψ_J = S_J diag(m), and 1 on the modal deck). Maxima are sought per span (``spans``);
the nodes over the supports are the recorder's, which keeps their moments every step.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..generated import fd_stencils
from ..modelgen.grid import BEAM_STENCILS, MOMENT_STENCILS


def local_moment_factor(stencil: int, moment_stencil: int) -> float | None:
    """c with D2_m = D2 − c D2² when the beam's D4 = D2² (D2 the 3-point stencil), else None.

    Then the FD static moment under nodal forces F is the exact beam's plus c Δx F at the
    loaded nodes (K y = f gives M = Δx² D2_m D2⁻² f): c = 0 for the 3-point moment stencil,
    1/12 for the 5-point one, both with the 5-point beam stencil. Checked on the symbols.
    """
    theta = np.linspace(0.1, np.pi, 16)
    d2 = fd_stencils.SINE_SYMBOL[MOMENT_STENCILS[3]](theta)
    d4 = fd_stencils.SINE_SYMBOL[BEAM_STENCILS[stencil]](theta)
    dm = fd_stencils.SINE_SYMBOL[MOMENT_STENCILS[moment_stencil]](theta)
    c = (d2 - dm) / d2 ** 2
    if not (np.allclose(d4, d2 ** 2, rtol=1e-12) and np.allclose(c, c[0], rtol=1e-12,
                                                                   atol=1e-14)):
        return None
    return float(c[0])


@lru_cache(maxsize=4)
def deck_for(beam, modes: int) -> Deck:
    """The sine deck for the simple span, the modal deck for any other beam (cached: a sweep
    runs many batches on one bridge; the decks are read only)."""
    return SineDeck(beam, modes) if beam.is_simple else ModalDeck(beam, modes)


class Deck:
    """What both decks share: the J integrated modes at points and nodes, the spans' node
    ranges the maxima are sought over (``spans``), and each mode's share of the support
    reactions. Forces are in N, pressing on the deck; (i, wl, wr) are ``Beam.point_weights``
    of the axles."""

    has_envelope = False
    """The first vehicle's static maximum alone comes from ``vehicle_envelope`` (else it is one
    more load set of the maxima search), and each vehicle's ``static_peaks`` tighten the
    recorder's bounds."""
    full_fields = True
    """``loaded_maxima`` evaluates every node of a row (else a few: those where its static
    moment may be largest)."""

    def __init__(self, beam, modes: int, moment_shapes: np.ndarray,
                 curvature_shapes: np.ndarray):
        """``moment_shapes`` (n, J): the moment field per recorded coordinate r_j;
        ``curvature_shapes`` (n, J): y'' of each mode at the unknowns (the moment stencil's)."""
        self.beam, self.span, self.dx, self.modes = beam, beam.span_m, beam.dx_m, modes
        self.n = beam.n_unknowns
        self.shapes = np.ascontiguousarray(np.array(beam.modal_shapes)[:, :modes])   # (n, J)
        self.moment_shapes = np.ascontiguousarray(moment_shapes)                      # (n, J)
        self.interpolation = self._interpolation(self.shapes)                     # (N + 1, 2J)
        self.curvature_interpolation = self._interpolation(curvature_shapes)
        self.x = np.array(beam.node_positions_m)                                     # (n,)
        # Σ_q R_s(x_q) (m_q/μ) Φ_j(x_q): each mode's share of each support's reaction
        nodes = np.arange(self.n) + beam.layout.first
        relative = beam.mass_vector_kg_m / beam.mass_per_length_kg_m
        self.reaction_shapes = np.ascontiguousarray(
            ((beam.reaction_influence[:, nodes] * relative) @ self.shapes).T)  # (J, supports)
        #: the unknowns of each span, over which maxima are sought
        self.spans = tuple(slice(int(u[0]), int(u[-1]) + 1) for u in beam.span_unknowns)

    def _interpolation(self, shapes: np.ndarray) -> np.ndarray:
        """(N + 1, 2J): at row n = 0..N−1 the J shapes at node n (columns < J) and their rise
        to node n + 1 (columns ≥ J), zero at the nodes that do not move (rigid supports, as
        ``Beam.point_weights``); row N is zero, for points off the deck. A point's row is one
        contiguous read."""
        lay, N = self.beam.layout, self.beam.elements
        nodal = np.zeros((self.modes, N + 1))
        nodal[:, lay.first:lay.last + 1] = np.where(self.beam.pinned, 0.0, shapes.T)
        return np.ascontiguousarray(np.concatenate([
            np.concatenate([nodal[:, :-1], np.diff(nodal, axis=1)]),
            np.zeros((2 * self.modes, 1))], axis=1).T)

    def at_points(self, x_m: np.ndarray, slopes: bool, curvatures: bool = False):
        """ψ_j = Φ_j(x) of the integrated modes at points x (..., J), linear between nodes;
        with ``slopes`` dψ_j/dx in 1/m, with ``curvatures`` the modes' y'' interpolated
        likewise (else None); all zero off the deck."""
        node, xi, on_span = self.beam.element_at(x_m)
        row = np.where(on_span, node, self.beam.elements)
        psi, rise = self._interpolate(self.interpolation, row, xi)
        kappa = self._interpolate(self.curvature_interpolation, row, xi)[0] if curvatures \
            else None
        return psi, rise / self.dx if slopes else None, kappa

    def _interpolate(self, table, row, xi):
        """The values at the points (..., J), modes last as the step reads them, and their
        rise over the element (..., J)."""
        rows = table.take(row, axis=0)
        rise = rows[..., self.modes:]
        value = rise * xi[..., None]
        value += rows[..., :self.modes]
        return value, rise

    def at_node(self, coefficients: np.ndarray, node: int) -> np.ndarray:
        """Σ_j≤J c_j Φ_j at one node, (..., J) → (...), summed the same way whatever the
        leading shape (a matrix–vector product's order depends on it)."""
        return (coefficients * self.shapes[node]).sum(axis=-1)

    def modal_field(self, coefficients: np.ndarray) -> np.ndarray:
        """Σ_j≤J c_j Φ_j at every node: (B, J) → (B, n), each row summed the same way whatever
        the number of rows (a BLAS product's order depends on the shape)."""
        return np.einsum("bj,nj->bn", coefficients, self.shapes)

    def moments_at(self, watch: np.ndarray, coordinates, i, wl, wr, loads) -> np.ndarray:
        """The moment at the unknowns ``watch`` (W,) under K load sets (..., A, K): the
        recorded coordinates' dynamic part (..., J) added to the first set's static moment,
        (..., W, K)."""
        shape, P = i.shape[:-1], 2 * i.shape[-1]
        nodes = np.concatenate([i, i + 1], axis=-1).reshape(-1, P)
        at = np.broadcast_to(watch, (len(nodes), len(watch)))
        influence = self.influence(at, nodes).reshape(*shape, len(watch), P)
        out = np.einsum("...wq,...qk->...wk", influence, np.concatenate(
            [wl[..., None] * loads, wr[..., None] * loads], axis=-2))
        out[..., 0] += (coordinates[..., None, :] * self.moment_shapes[watch]).sum(axis=-1)
        return out

    def span_maxima(self, field: np.ndarray):
        """Each row's largest value over each span and its node: (B, n) → (B, R), (B, R)."""
        nodes = np.stack([np.argmax(field[:, r], axis=1) + r.start for r in self.spans],
                         axis=1)
        return np.take_along_axis(field, nodes, axis=1), nodes

    def deflection_bound(self, i, wl, wr, loads) -> np.ndarray:
        """An upper bound of ``deflection_field`` at any node under loads (..., A):
        Σ_a |F_a| (w_i h_i + w_{i+1} h_{i+1}), h_q the largest |deflection| anywhere per unit
        force at node q (``peaks``), spread as the load is."""
        h = self.peaks
        return (np.abs(loads) * (wl * h[i] + wr * h[i + 1])).sum(axis=-1)


class SineDeck(Deck):
    """The simple span's deck: J sine modes and the closed-form FD static moment (module
    docstring). Modes above J follow the axle forces statically: their moment is kept in
    full, through the static field, and their deflection under the wheels (about
    Σ_j>J j⁻⁴/Σ_j j⁻⁴ of the deck's static flexibility) is left out of the contact."""

    has_envelope = True
    full_fields = False

    def __init__(self, beam, modes: int):
        theta = np.pi * np.arange(1, beam.elements) / beam.elements
        #: the moment stencil's symbol of each integrated mode: D2_m S_j = symbol_j S_j
        self.symbol = fd_stencils.SINE_SYMBOL[MOMENT_STENCILS[beam.moment_stencil]](
            theta)[:modes]
        shapes = np.array(beam.modal_shapes)[:, :modes]
        super().__init__(beam, modes, shapes, shapes * (self.symbol / beam.dx_m ** 2))
        self.local = local_moment_factor(beam.stencil, beam.moment_stencil) * self.dx
        self.field_bound = np.sqrt(2 / beam.elements)  # |S_j(x)| ≤ √(2/N)
        self.peaks = self._deflection_peaks()

    def moment_factors(self, beam) -> np.ndarray:
        """m_j = EI symbol_j/Δx² of a scenario's beam: M = S (m ⊙ d)."""
        return beam.flexural_rigidity_n_m2 / beam.dx_m ** 2 * self.symbol

    @staticmethod
    def deflection_scale(beam) -> float:
        """The deflection fields and bounds are EI times the deflection (their kernels are
        EI-free)."""
        return beam.flexural_rigidity_n_m2

    def dynamic_bound(self, coefficients: np.ndarray) -> np.ndarray:
        """An upper bound of Σ_j≤J c_j S_j over every node: √(2/N) Σ_j |c_j|."""
        return self.field_bound * np.abs(coefficients).sum(axis=-1)

    def moment_bound(self, coordinates: np.ndarray) -> np.ndarray:
        """An upper bound of the dynamic moment Σ_j r_j S_j over the span: (..., 1)."""
        return self.dynamic_bound(coordinates)[..., None]

    def static_bound(self, x, i, wl, wr, loads) -> np.ndarray:
        """An upper bound of the static moment anywhere under K load sets (..., A, K) at the
        points x: (..., 1, K). Γ(p, q) ≤ Γ(q, q) and x(L − x) is concave (its interpolation
        between nodes lies below it), so Σ_a (x_a (L − x_a)/L + c Δx)|F_a| over the axles on
        the span."""
        L = self.span
        own = np.where((x >= 0) & (x <= L), x * (L - x) / L + self.local, 0.0)
        return np.einsum("...a,...ak->...k", own, np.abs(loads))[..., None, :]

    def loaded_maxima(self, coordinates, i, wl, wr, loads):
        """At the loaded nodes under K load sets (B, A, K) (the first the tyre forces): the
        dynamic moment's largest value and its node, an upper bound of it over every node, and
        each other set's static maximum: (B, 1) each, (B, 1, K − 1)."""
        nodes, moments = self.static_moment_at_loads(i, wl, wr, loads)
        dynamic = np.einsum("bpj,bj->bp", self.moment_shapes.take(nodes, axis=0), coordinates) \
            + moments[:, :, 0]
        best = np.argmax(dynamic, axis=1)
        rows = np.arange(len(best))
        upper = (np.maximum(moments[:, :, 0].max(axis=1), 0.0)
                 + self.local * np.abs(loads[:, :, 0]).sum(axis=1)
                 + self.dynamic_bound(coordinates))
        return (dynamic[rows, best][:, None], nodes[rows, best][:, None], upper[:, None],
                np.maximum(moments[:, :, 1:].max(axis=1), 0.0)[:, None])

    def moment_field(self, coordinates, i, wl, wr, forces) -> np.ndarray:
        """(MA)'s moment at every node (B, n) from the coordinates (B, J) and forces (B, A)."""
        return self.modal_field(coordinates) + self.static_moment(
            self.nodal_forces(i, wl, wr, forces))

    def deflection_field(self, i, wl, wr, forces) -> np.ndarray:
        """EI times the static downward deflection of the forces (B, A) at every node."""
        return self.static_deflection(self.nodal_forces(i, wl, wr, forces))

    def nodal_forces(self, i, wl, wr, forces) -> np.ndarray:
        """Axle forces (B, A) in N spread on the two nearest unknowns: (B, n)."""
        B = forces.shape[0]
        rows = np.arange(B)[:, None] * self.n
        values = np.concatenate([forces * wl, forces * wr], axis=1).ravel()
        index = np.concatenate([rows + i, rows + i + 1], axis=1).ravel()
        return np.bincount(index, values, minlength=B * self.n).reshape(B, self.n)

    def running_moment(self, nodal: np.ndarray) -> np.ndarray:
        """Γ F: the exact beam's (and the 3-point stencil's) static moment at every node,
        Σ_q min(x_p, x_q)(L − max(x_p, x_q))/L F_q, under nodal forces F (B, n), by two
        running sums."""
        arm = self.x * nodal
        below = np.cumsum(arm, axis=1) - arm                    # Σ_{q<p} x_q F_q
        load_below = np.cumsum(nodal, axis=1) - nodal           # Σ_{q<p} F_q
        total, total_arm = load_below[:, -1:] + nodal[:, -1:], below[:, -1:] + arm[:, -1:]
        return below + self.x * (total - load_below - total_arm / self.span)

    def static_moment(self, nodal: np.ndarray) -> np.ndarray:
        """FD static moment at every node (N·m, sagging +) under nodal forces (B, n) in N."""
        return self.running_moment(nodal) + self.local * nodal

    def static_deflection(self, nodal: np.ndarray) -> np.ndarray:
        """EI times the FD static deflection (downward) at every node under nodal forces
        (B, n) in N: Δx Γ(Γ F), N·m³.

        With D4 = D2² (D2 the 3-point stencil, hinged) K y = f reads D2² y = −Δx³ F/EI and
        the 3-point moment is Γ F = −Δx D2⁻¹ F, so y_down = −y = (Δx³/EI) D2⁻¹ D2⁻¹ F =
        (Δx/EI) Γ(Γ F): the moment field taken as nodal forces once more.
        """
        return self.dx * self.running_moment(self.running_moment(nodal))

    def _deflection_peaks(self) -> np.ndarray:
        """h_q = max_p g(p, q) (m³, at EI = 1) of the FD deflection kernel g = Δx Γ² per unit
        force at each node q: the beam's deflection influence plus Δx² Γ/6 (DESIGN §1.8)."""
        x, L, out = self.x, self.span, np.empty(self.n)
        for a in range(0, self.n, 256):
            xq = x[a:a + 256, None]
            lo, hi = np.minimum(x, xq), np.maximum(x, xq)
            gamma = lo * (L - hi) / L
            out[a:a + 256] = (gamma * (2 * L * hi - hi * hi - lo * lo + self.dx ** 2) / 6
                              ).max(axis=1)
        return out

    def vehicle_envelope(self, offsets_m: np.ndarray, loads_n: np.ndarray):
        """One vehicle's largest static moment as a function of its front axle's position x_f.

        Between consecutive breakpoints b_k (an axle on a node) every load stays on the same
        two nodes with weights linear in x_f, so the FD static moment at each loaded node is a
        line M_p = a_p + c_p x_f there. Returns b (m) and a (N·m), c (N) per interval and node.
        """
        breaks = self.breakpoints(offsets_m)
        width = np.diff(breaks)
        probes = np.stack([breaks[:-1] + width / 4, breaks[:-1] + 3 * width / 4])  # (2, K)
        i, wl, wr = self.beam.point_weights(probes[..., None] - offsets_m)
        shape = (-1, len(offsets_m))
        _, moments = self.static_moment_at_loads(
            i.reshape(shape), wl.reshape(shape), wr.reshape(shape),
            np.broadcast_to(loads_n, wl.shape).reshape(*shape, 1))
        moments = moments[..., 0].reshape(2, len(width), -1)          # same nodes at both
        slope = (moments[1] - moments[0]) / (probes[1] - probes[0])[:, None]
        return breaks, moments[0] - slope * probes[0][:, None], slope

    @staticmethod
    def envelope_maximum(envelope, front_m: np.ndarray) -> np.ndarray:
        """The largest static moment (N·m, at least 0) of ``vehicle_envelope`` at positions x_f."""
        breaks, intercept, slope = envelope
        k = np.searchsorted(breaks, front_m, side="right") - 1
        inside = (k >= 0) & (k < len(breaks) - 1)
        k = np.clip(k, 0, len(breaks) - 2)
        values = (intercept[k] + slope[k] * front_m[..., None]).max(axis=-1)
        return np.where(inside, np.maximum(values, 0.0), 0.0)

    def breakpoints(self, offsets_m: np.ndarray) -> np.ndarray:
        """The front positions x_f (m) where an axle of a vehicle (offsets behind its front)
        is on a node, supports included, sorted."""
        nodes = np.arange(self.n + 2) * self.dx
        return np.unique((nodes[:, None] + offsets_m[None, :]).ravel())

    def static_peaks(self, offsets_m: np.ndarray, loads_n: np.ndarray):
        """Bounds of one vehicle's largest static moment and EI times its largest downward
        deflection over the nodes as its front axle moves. Between consecutive breakpoints b_k
        every load stays on the same two nodes with weights linear in x_f, so both fields are
        linear in x_f at every node there, and their largest over the nodes is at most the
        larger of their largest at b_k and b_{k+1}. Returns b (K + 1,) and those bounds (2, K),
        at least 0."""
        breaks = self.breakpoints(offsets_m)
        i, wl, wr = self.beam.point_weights(breaks[:, None] - offsets_m)
        loads = np.broadcast_to(loads_n, wl.shape)
        _, moments = self.static_moment_at_loads(i, wl, wr, loads[..., None])
        at = np.maximum(np.stack([moments[..., 0].max(axis=1),
                                  self.deflection_field(i, wl, wr, loads).max(axis=1)]), 0.0)
        return breaks, np.maximum(at[:, :-1], at[:, 1:])

    @staticmethod
    def peaks_at(peaks, front_m: np.ndarray) -> np.ndarray:
        """``static_peaks``'s bounds (2, ...) at front positions x_f (0 off the deck)."""
        breaks, bounds = peaks
        k = np.searchsorted(breaks, front_m, side="right") - 1
        inside = (k >= 0) & (k < len(breaks) - 1)
        return np.where(inside, np.take(bounds, np.clip(k, 0, bounds.shape[1] - 1), axis=1),
                        0.0)

    def influence(self, at: np.ndarray, nodes: np.ndarray) -> np.ndarray:
        """FD static moment at unknowns ``at`` (B, P) per unit force at ``nodes`` (B, Q), m."""
        x, xq = self.x[at][:, :, None], self.x[nodes][:, None, :]
        exact = np.minimum(x, xq) * (self.span - np.maximum(x, xq)) / self.span
        return exact + self.local * (at[:, :, None] == nodes[:, None, :])

    def static_moment_at_loads(self, i, wl, wr, loads: np.ndarray):
        """Static moment at the loaded nodes under K sets of axle loads (B, A, K).

        Returns the loaded unknowns sorted along the span (B, 2A) and the moments there
        (B, 2A, K). The FD static moment is linear between loaded nodes
        and zero at the supports, so its maximum over the span is among these values (or 0).
        Sorted, both sums of M_p run along the loads: O(A) work per scenario.
        """
        B, P = i.shape[0], 2 * i.shape[1]
        nodes = np.concatenate([i, i + 1], axis=1)                        # (B, 2A) unknowns
        key = np.sort(nodes * P + np.arange(P), axis=1)                   # node, then order
        nodes, order = key // P, key % P
        flat = (order + P * np.arange(B)[:, None]).ravel()
        weights = np.concatenate([wl, wr], axis=1).ravel()[flat].reshape(B, P, 1)
        w = weights * np.concatenate([loads, loads], axis=1).reshape(B * P, -1)[flat].reshape(
            B, P, -1)
        # along the loads (axis 0) the running sums are whole-row additions; with W_p, X_p the
        # sums of w_q and x_q w_q over q ≤ p and R the left reaction, M_p = x_p (R − W_p) + X_p
        x = self.x[nodes].T[..., None]                                    # (2A, B, 1)
        w = np.ascontiguousarray(w.transpose(1, 0, 2))                    # (2A, B, K)
        load, arm = np.cumsum(w, axis=0), np.cumsum(x * w, axis=0)
        moment = x * (load[-1] - arm[-1] / self.span - load) + arm
        if self.local:  # c Δx times the whole force on the node (axles may share one)
            nodes_t = nodes.T
            ends = np.concatenate([nodes_t[1:] != nodes_t[:-1], np.ones((1, B), bool)])
            starts = np.concatenate([np.ones((1, B), bool), ends[:-1]])
            rows = np.arange(P)[:, None]
            end = np.minimum.accumulate(np.where(ends, rows, P)[::-1], axis=0)[::-1]
            start = np.maximum.accumulate(np.where(starts, rows, 0), axis=0)
            node_force = (np.take_along_axis(load, end[..., None], axis=0)
                          - np.take_along_axis(load - w, start[..., None], axis=0))
            moment = moment + self.local * node_force
        return nodes, moment.transpose(1, 0, 2)


LINEARITY_RTOL = 1e-9
"""The modal deck seeks maxima at breakpoints when no unit load's static moment strays further
than this share of the kernel's largest entry from its interpolation through them (rounding),
else over every node."""


class ModalDeck(Deck):
    """Any other beam's deck: J numerical modes, their moment shapes Ψ = M Φ and the dense
    static kernels of (MA), per unit force pressing at each unknown: the moment
    G(p, q) = −(M K⁻¹)[p, q]/Δx (m) and the downward deflection K⁻¹[p, q]/Δx (m/N). Bounds
    come from column maxima: the largest G(p, q) and −G(p, q) over a span's nodes p per loaded
    node q, likewise of Ψ_j per mode, and of |Φ_j| and |K⁻¹[p, q]|/Δx for the deflection.

    On the strain energy's operator (``beam_operator``) K y = f reads D2ᵀ(w ⊙ M₃) = Δx² f for
    the 3-point moment M₃ = EI κ: the static moment is linear between loaded nodes and
    supports, and the 5-point one on a uniform section adds local terms there, which reach
    their neighbours. So a static moment is linear between its *breakpoints*: the loaded
    nodes and the supports (with ``width`` neighbours each) and the spans' ends. That is
    checked on the kernel (``linearity_error``), for no neighbours, then one; where it holds
    the maxima of a row are sought at its breakpoints, as the sine deck's at its loaded nodes,
    else over every node (``full_fields``)."""

    def __init__(self, beam, modes: int):
        import scipy.linalg  # here: the sine deck needs no SciPy

        shapes = np.array(beam.modal_shapes)[:, :modes]
        super().__init__(beam, modes, beam.moment_matrix() @ shapes,
                         beam.curvature_matrix() @ shapes)
        flexibility = scipy.linalg.cho_solve(beam.stiffness_factor, np.eye(self.n))
        # rows: the loaded unknown q; columns: the node p of the response
        self.moment_kernel = np.ascontiguousarray(-beam.moment_influence.T / self.dx)
        self.deflection_kernel = np.ascontiguousarray(flexibility.T / self.dx)
        # per span the largest moment of a unit force pressing at each node, and the most
        # hogging (as −M), (R, n); likewise of each moment shape, (J, R) each
        self.reach = np.stack([[m[:, r].max(axis=1) for r in self.spans]
                               for m in (self.moment_kernel, -self.moment_kernel)])
        self.moment_peaks = np.stack([[m[r].max(axis=0) for r in self.spans] for m in (
            self.moment_shapes, -self.moment_shapes)]).transpose(0, 2, 1)
        self.shape_peaks = np.abs(self.shapes).max(axis=0)                          # (J,)
        self.peaks = np.abs(self.deflection_kernel).max(axis=1)                     # (n,)
        self.supports = np.array([u for u in beam.support_unknowns if u is not None], int)
        self.full_fields = True
        for width in (0, 1):  # the fewest neighbours that keep the moment linear between
            self.width = width
            error = self.linearity_error()
            if error <= LINEARITY_RTOL:
                #: the moment of loads F_a off their breakpoints' interpolation is at most
                #: this times Σ_a |F_a| (m)
                self.linearity_margin = error * np.abs(self.moment_kernel).max()
                self.full_fields = False
                break

    def breakpoints(self, i: np.ndarray) -> np.ndarray:
        """The breakpoints (..., C) of loads on the unknowns (i, i + 1) (..., A): those nodes
        and the supports, each with ``width`` neighbours, and the spans' ends."""
        reach = np.arange(-self.width, self.width + 1)
        loaded = np.add.outer(np.concatenate([i, i + 1], axis=-1), reach)
        fixed = np.concatenate([np.add.outer(self.supports, reach).ravel(),
                                [end for r in self.spans for end in (r.start, r.stop - 1)]])
        return np.clip(np.concatenate([loaded.reshape(*i.shape[:-1], -1), np.broadcast_to(
            fixed, (*i.shape[:-1], len(fixed)))], axis=-1), 0, self.n - 1)

    def linearity_error(self) -> float:
        """The largest distance of a unit load's static moment from its interpolation through
        its breakpoints, over the loaded nodes, relative to the kernel's largest entry."""
        p = np.arange(self.n)
        worst = 0.0
        for row, at in zip(self.moment_kernel, self.breakpoints(p[:, None]), strict=True):
            at = np.unique(at)
            worst = max(worst, np.abs(row - np.interp(p, at, row[at])).max())
        return float(worst / np.abs(self.moment_kernel).max())

    def moment_factors(self, beam) -> np.ndarray:
        """1 for every mode: the recorded coordinates are d itself (M = Ψ d)."""
        return np.ones(self.modes)

    @staticmethod
    def deflection_scale(beam) -> float:
        """The deflection fields and bounds are the deflection itself."""
        return 1.0

    def dynamic_bound(self, coefficients: np.ndarray) -> np.ndarray:
        """An upper bound of Σ_j≤J c_j Φ_j over every node: Σ_j |c_j| max_p |Φ_j(p)|."""
        return np.abs(coefficients) @ self.shape_peaks

    def moment_bound(self, coordinates: np.ndarray) -> np.ndarray:
        """An upper bound of the dynamic moment Σ_j r_j Ψ_j over each span, Σ_j of r_j times
        the largest Ψ_j there or −r_j times the largest −Ψ_j: (..., R)."""
        up, down = self.moment_peaks
        return np.maximum(coordinates, 0.0) @ up + np.maximum(-coordinates, 0.0) @ down

    def static_bound(self, x, i, wl, wr, loads) -> np.ndarray:
        """An upper bound of the static moment over each span under K load sets (..., A, K)
        at the points (i, wl, wr): Σ_a of F_a times the largest moment per unit force there,
        or −F_a times the largest −M, both spread as the load is (the weights are ≥ 0):
        (..., R, K)."""
        up, down = (np.moveaxis(wl * m[:, i] + wr * m[:, i + 1], 0, -2) for m in self.reach)
        return up @ np.maximum(loads, 0.0) + down @ np.maximum(-loads, 0.0)

    def loaded_maxima(self, coordinates, i, wl, wr, loads):
        """Per span, under K load sets (B, A, K) (the first the tyre forces): the dynamic
        moment's largest value at the breakpoints and its node, an upper bound of it over every
        node (its static part's largest value at the breakpoints, ``linearity_margin`` and
        ``moment_bound``), and each other set's static maximum: (B, R) each, (B, R, K − 1).
        Without ``full_fields`` over the breakpoints, else over every node (the value its own
        bound)."""
        if self.full_fields:
            fields = self._fields(self.moment_kernel, i, wl, wr, loads)
            fields[:, 0] += np.einsum("bj,nj->bn", coordinates, self.moment_shapes)
            value, node = self.span_maxima(fields[:, 0])
            statics = np.stack([fields[:, 1:, r].max(axis=2) for r in self.spans], axis=1)
            return value, node, value, statics
        at = self.breakpoints(i)                                                   # (B, C)
        nodes = np.concatenate([i, i + 1], axis=1)                                # (B, Q)
        weights = np.concatenate([wl[:, None] * loads.transpose(0, 2, 1),
                                  wr[:, None] * loads.transpose(0, 2, 1)], axis=2)  # (B, K, Q)
        static = weights @ self.moment_kernel[nodes[:, :, None], at[:, None, :]]  # (B, K, C)
        dynamic = static[:, :1] + (self.moment_shapes[at] @ coordinates[..., None]).transpose(
            0, 2, 1)
        outside = np.stack([np.where((at >= r.start) & (at < r.stop), 0.0, -np.inf)
                            for r in self.spans], axis=1)                          # (B, R, C)
        values = np.concatenate([dynamic, static], axis=1)[:, None] + outside[:, :, None]
        best = np.argmax(values[:, :, 0], axis=2)                                  # (B, R)
        peaks = values.max(axis=3)                                              # (B, R, 1 + K)
        upper = (peaks[..., 1] + self.moment_bound(coordinates)
                 + self.linearity_margin * np.abs(loads[..., 0]).sum(axis=1)[:, None])
        return peaks[..., 0], np.take_along_axis(at, best, axis=1), upper, peaks[..., 2:]

    def moment_field(self, coordinates, i, wl, wr, forces) -> np.ndarray:
        """(MA)'s moment at every node (B, n) from the coordinates (B, J) and forces (B, A)."""
        return (self._fields(self.moment_kernel, i, wl, wr, forces[..., None])[:, 0]
                + np.einsum("bj,nj->bn", coordinates, self.moment_shapes))

    def deflection_field(self, i, wl, wr, forces) -> np.ndarray:
        """The static downward deflection of the forces (B, A) at every node, m."""
        return self._fields(self.deflection_kernel, i, wl, wr, forces[..., None])[:, 0]

    def influence(self, at: np.ndarray, nodes: np.ndarray) -> np.ndarray:
        """FD static moment at unknowns ``at`` (B, P) per unit force at ``nodes`` (B, Q), m."""
        return self.moment_kernel[nodes[:, None, :], at[:, :, None]]

    def _fields(self, kernel, i, wl, wr, loads) -> np.ndarray:
        """Σ_a F_ak (wl_a kernel[i_a] + wr_a kernel[i_a + 1]) for each row and load set k of
        loads (B, A, K): (B, K, n), a sparse (B·K × n) by dense product whose rows are each
        summed in the order of their loads, whatever the number of rows."""
        import scipy.sparse  # here: the sine deck needs no SciPy

        B, A, K = loads.shape
        nodes = np.concatenate([i, i + 1], axis=1)                                # (B, 2A)
        weights = np.concatenate([wl[..., None] * loads, wr[..., None] * loads], axis=1)
        data = weights.transpose(0, 2, 1).ravel()
        columns = np.broadcast_to(nodes[:, None, :], (B, K, 2 * A)).ravel()
        spread = scipy.sparse.csr_matrix((data, columns, np.arange(0, data.size + 1, 2 * A)),
                                         shape=(B * K, self.n))
        return (spread @ kernel).reshape(B, K, self.n)
