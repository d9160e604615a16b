"""The smooth objective J_p(θ) of a critical-speed search, built in CasADi (package docstring,
step 2): the batched runtime's step written once and repeated by ``mapaccum``, the maximum as a
log-sum-exp of sharpness p and the no-uplift switch as a logistic weight, differentiated in
forward mode as the loop runs."""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi
import numpy as np

from ...generated import fd_stencils
from ...modelgen.errors import InputError
from ...modelgen.grid import MOMENT_STENCILS
from ..case import Case
from ..coupling import CoupledSystem
from ..events import travel_to_x_m
from ..integrators import time_axis
from ..road import Ramp, Sine, Smooth, Step, Table
from .variation import Varied, case_at, motion


@dataclass(frozen=True)
class Stage:
    """One sharpness stage of a refinement (module docstring, step 3)."""

    sharpness: float       # p of the log-sum-exp, 1/(objective units)
    evaluations: int       # at most this many evaluations of J_p and its gradient
    trust: float           # searched half-width around the last stage's point, of the bracket's
    tolerance: float       # a step below this fraction of the bracket's half-width ends it


#: With the FD shapes (one vehicle) the graph is the batched runtime's discrete model (at
#: FD_MODES modes) and its derivative is that of the exact objective at large p: sharpen to
#: p = 1e5; the first stage only locates the peak, the last only polishes it.
FD_STAGES = (Stage(1e3, 5, 1.0, 5e-2), Stage(1e4, 3, 0.25, 1e-2), Stage(1e5, 2, 0.05, 5e-3))
#: With the continuous shapes the positions of one vehicle at a step move with another's
#: speed, and the maximum, found where an axle passes a node, is sampled at positions that
#: shift with the speed: its derivative carries that sampling's saw-tooth, averaged out only
#: while the log-sum-exp spans many steps. Stop at p = 1e3 (a width of 1e-3 in DAF).
CONTINUOUS_STAGES = (Stage(1e2, 6, 1.0, 1e-2), Stage(1e3, 5, 0.25, 1e-3))
#: Width of the smoothed contact switch, as a fraction of the largest static axle load.
CONTACT_SMOOTHING = 1e-3
#: Observation window: nodes within this fraction of the span of a seen point of maximum.
WINDOW_FRACTION = 0.1
#: Dynamic sine modes of the continuous-shape graph; the others respond quasi-statically.
CONTINUOUS_MODES = 30
#: Dynamic sine modes of the FD-shape graph, the others following the tyre forces statically:
#: the node-passing of the FD loads (v/Δx) excites the first few tens, and under Wilson-θ the
#: modes up to 100 still move the peak a little (package docstring, step 2).
FD_MODES = 100


def _smooth_step(x, width):
    """A smooth 0 → 1 step at x = 0 of the given width (logistic)."""
    return 0.5 * (1 + casadi.tanh(x / (2 * width)))


def _smooth_min(a, b, width):
    """min(a, b) with its kink rounded over ``width``: (a + b − √((a − b)² + width²))/2."""
    return 0.5 * (a + b - casadi.sqrt((a - b) ** 2 + width ** 2))


def _softplus(z, width):
    """width·log(1 + exp(z/width)), written without overflow; → max(0, z) as width → 0."""
    return casadi.fmax(z, 0) + width * casadi.log1p(casadi.exp(-casadi.fabs(z) / width))


def _contact_solve(matrix, rhs):
    """x with (I + R) x = rhs, ``matrix`` = I + R, by elimination without pivoting (a third of
    the operations of a symbolic QR): R is the tyres' stiffness and damping times the deck's and
    vehicles' flexibility, small beside I, so the pivots stay near 1."""
    n = rhs.numel()
    rows = [[matrix[i, j] for j in range(n)] for i in range(n)]
    b = [rhs[i] for i in range(n)]
    for k in range(n):
        for i in range(k + 1, n):
            factor = rows[i][k] / rows[k][k]
            rows[i] = [rows[i][j] - factor * rows[k][j] if j > k else 0 for j in range(n)]
            b[i] = b[i] - factor * b[k]
    x = [None] * n
    for i in reversed(range(n)):
        x[i] = (b[i] - sum((rows[i][j] * x[j] for j in range(i + 1, n)), 0)) / rows[i][i]
    return casadi.vertcat(*x)


def _road_expression(road, x, span_m: float, width: float):
    """Road elevation r(x) and slope r'(x) as CasADi expressions (the profile's own rule)."""
    if isinstance(road, Smooth):
        return 0 * x, 0 * x
    if isinstance(road, Sine):
        k = 2 * math.pi / road.wavelength_m
        on = (1 if road.extent == "everywhere" else
              _smooth_step(x, width) * _smooth_step(span_m - x, width))
        amplitude = road.amplitude_m
        return amplitude * casadi.sin(k * x) * on, amplitude * k * casadi.cos(k * x) * on
    if isinstance(road, Ramp):
        rise = (x - road.start_m) / (road.end_m - road.start_m)
        inside = _smooth_step(x - road.start_m, width) * _smooth_step(road.end_m - x, width)
        return (road.height_m * casadi.fmin(casadi.fmax(rise, 0), 1),
                road.height_m / (road.end_m - road.start_m) * inside)
    if isinstance(road, Step):
        return road.height_m * _smooth_step(x - road.at_m, width), 0 * x
    if isinstance(road, Table):
        points, values = np.asarray(road.x_m), np.asarray(road.r_m)
        slopes = np.diff(values) / np.diff(points)
        clipped = casadi.fmin(casadi.fmax(x, points[0]), points[-1])
        elevation = casadi.pw_lin(clipped, casadi.DM(points), casadi.DM(values))
        inside = _smooth_step(x - points[0], width) * _smooth_step(points[-1] - x, width)
        slope = casadi.pw_const(clipped, casadi.DM(points[1:-1]), casadi.DM(slopes)) * inside
        return elevation, slope
    raise InputError("road.profile", type(road).__name__, "a profile the optimiser knows")


def observation_window(beam, cops, fraction: float = WINDOW_FRACTION) -> np.ndarray:
    """Interior unknowns within ``fraction`` of the span of any of the points x/L ``cops``."""
    x = beam.node_positions_m / beam.span_m
    near = np.zeros(x.shape, bool)
    for cop in cops:
        near |= np.abs(x - cop) <= fraction + 1e-12
    return np.flatnonzero(near)


def _log_sum_exp(running, z, sharpness):
    """log(exp(r_s) + Σ_i exp(p_s z_i)) for each sharpness p_s, written without overflow."""
    out, largest = [], casadi.mmax(z)
    for s, p in enumerate(sharpness):
        top = casadi.fmax(running[s], p * largest)
        out.append(top + casadi.log(casadi.exp(running[s] - top)
                                    + casadi.sum1(casadi.exp(p * z - top))))
    return casadi.vertcat(*out)


def _fd_weights(beam, modes: int, observed_moments: np.ndarray, axles: int):
    """The FD model at the axles as functions of their positions (1, A): the load weights of
    the first ``modes`` sine modes (K, A), their slope weights (K, A) and the moment of the
    modes above at the observed nodes per unit tyre force (X, A).

    The FD load weights are the linear interpolation of the nodal values (zero at the supports
    and off the span), the slope weights its derivative along x. The modes above K follow the
    loads statically (mode acceleration): q_j = −(ψᵀF)_j/(Δx k_j), so a unit force at a node
    moves the observed moments by −Σ_j>K m_oj S_j(node)/(Δx k_j); ``observed_moments`` holds
    m_oj, the moment at observed node o per unit q_j, for every mode j.
    """
    span = beam.span_m
    grid = np.concatenate([[-span, 0], beam.node_positions_m, [span, 2 * span]])
    shapes = np.array(beam.modal_shapes)

    def interpolated(name, nodal):
        padded = np.zeros((grid.size, nodal.shape[1]))
        padded[2:-2] = nodal
        return casadi.interpolant(name, "linear", [grid], padded.ravel())

    shape_at = interpolated("shapes", shapes[:, :modes])
    x = casadi.MX.sym("x")
    slope_at = casadi.Function("shape_slopes", [x], [casadi.jacobian(shape_at(x), x)])
    flexibility = beam.dx_m * beam.modal_stiffness_n_per_m2[modes:]
    quasi_static = interpolated("quasi_static",
                                -shapes[:, modes:] @ (observed_moments[:, modes:] / flexibility).T)
    return shape_at.map(axles), slope_at.map(axles), quasi_static.map(axles)


class SmoothObjective:
    """J_p(θ): the objective of a case as a smooth CasADi function of the varied quantities.

    The case at ``theta_ref`` fixes the step count (its Δt rule's); ``moment_ref_n_m`` scales
    the moments (the objective's static maximum, N·m; with a symbolic denominator only a
    scale); ``observe`` lists the interior unknowns where the moment is aggregated. The FD
    shapes (automatic for one vehicle whose speed alone varies, or ``fd_shapes``) keep
    ``modes`` dynamic sine modes (default ``FD_MODES``), the continuous shapes ``modes``
    (default ``CONTINUOUS_MODES``); the others follow the loads statically. One run of the
    loop gives J_p and ∂J_p/∂θ at the sharpness of every stage: calling the object returns
    those of one stage, and counts one gradient evaluation when θ is new.
    """

    def __init__(self, case: Case, varied: tuple[Varied, ...], theta_ref, objective: str,
                 observe, moment_ref_n_m: float, modes: int | None = None,
                 fd_shapes: bool | None = None):
        self.case, self.varied, self.objective = case, tuple(varied), objective
        self.evaluations = 0
        reference = case_at(case, self.varied, theta_ref)
        crossings = case.event.crossings
        fixed_positions = (len(crossings) == 1 and crossings[0].acceleration_m_s2 == 0
                           and all(q.kind == "speed" for q in self.varied))
        if fd_shapes and not fixed_positions:
            raise InputError("fd_shapes", fd_shapes, "False or None unless the event is one "
                             "vehicle at constant speed whose speed alone is varied")
        self.exact_shapes = fixed_positions if fd_shapes is None else fd_shapes
        self.stages = FD_STAGES if self.exact_shapes else CONTINUOUS_STAGES
        self.steps = len(time_axis(reference.event.duration_s, reference.dt_s)) - 1
        self.observe = np.asarray(observe, int)
        self._sharpness = [stage.sharpness for stage in self.stages]
        self._function, self._data = self._build(reference, np.asarray(theta_ref, float),
                                                 moment_ref_n_m, modes)
        self._last = None                      # (θ, J_p of each stage, their gradients)

    def __call__(self, theta, sharpness: float) -> tuple[float, np.ndarray]:
        theta = np.array(theta, float)
        if self._last is None or not np.array_equal(self._last[0], theta):
            values, gradients = self._function(theta, self._data)
            self._last = theta, np.array(values, float).ravel(), np.array(gradients, float)
            self.evaluations += 1
        stage = self._sharpness.index(sharpness)
        return float(self._last[1][stage]), self._last[2][stage].copy()

    def excess(self, sharpness: float) -> float | None:
        """The most J_p exceeds the maximum it smooths, log(nodes × steps)/p; None where the
        denominator is a log-sum-exp too."""
        return None if self.static_symbolic else math.log(self.observe.size * self.steps) / (
            sharpness)

    # the graph ------------------------------------------------------------------------------

    def _build(self, reference: Case, theta_ref, moment_ref, modes):
        """The graph: SX functions for the small algebra, MX for vectors and dense products.

        What depends on θ but not on the step (Δt, e_j, the vehicles' inverse) is computed
        once per evaluation and passed through the loop with its derivative along θ; the
        vehicles and the contact system of one step are one SX function; the modal vectors,
        the (axles × modes) shape products and the moment synthesis are MX operations on whole
        arrays. Each step carries the tangents ∂s/∂θ of its state (forward mode), so the
        derivative costs about one more run of the loop and no record of it.
        """
        system = CoupledSystem(reference.beam, reference.event, reference.scheme,
                               reference.dt_s, reference.uplift)
        beam, scheme, event = reference.beam, reference.scheme, reference.event
        n_unknowns = beam.elements - 1
        dt_ref, steps, n_theta = reference.dt_s, self.steps, len(self.varied)
        exact_shapes = self.exact_shapes
        K = (min(n_unknowns, FD_MODES if exact_shapes else CONTINUOUS_MODES) if modes is None
             else modes)
        if isinstance(K, bool) or not isinstance(K, int) or not 1 <= K <= n_unknowns:
            raise InputError("modes", modes, f"an integer in [1, {n_unknowns}]")
        dx, mu, span = beam.dx_m, beam.mass_per_length_kg_m, beam.span_m
        stiffness = beam.modal_stiffness_n_per_m2[:K]
        damping = beam.modal_damping[:K]
        phase = np.pi * np.arange(1, beam.elements) / beam.elements
        d2 = fd_stencils.SINE_SYMBOL[MOMENT_STENCILS[beam.moment_stencil]](phase)
        observed_moments = (np.array(beam.modal_shapes)[self.observe]
                            * beam.flexural_rigidity_n_m2 / dx ** 2 * d2 / moment_ref)  # (X, N)
        synthesis = casadi.DM(observed_moments[:, :K])
        sharpness = np.array(self._sharpness)
        S = sharpness.size
        beta, gamma, wilson = scheme.beta, scheme.gamma, scheme.theta
        P0 = system.static_loads
        kt, ct = system.tyre_stiffness, system.tyre_damping
        A, nd = P0.size, system.n_dofs
        W = system.wheel_map
        axle_vehicle = event.axle_vehicle
        accelerations = np.array([event.crossings[i].acceleration_m_s2 for i in axle_vehicle])
        signs = casadi.DM(event.axle_signs)  # dx/ds of each axle's vehicle
        width = dx / 4
        contact_width = CONTACT_SMOOTHING * float(P0.max(initial=1.0))

        def duration(speeds, x0s):
            exits = []
            for c, v, x in zip(event.crossings, speeds, x0s, strict=True):
                d = span + c.vehicle.length_m - x
                a = c.acceleration_m_s2
                exits.append(d / v if a == 0 else  # the root without cancellation
                             2 * d / (v + casadi.sqrt(v * v + 2 * a * d)))
            out = exits[0]
            for e in exits[1:]:
                out = casadi.fmax(out, e)
            return out + event.free_vibration_s

        ref_duration = float(duration(*motion(self.case, self.varied, list(theta_ref))))

        def axle_motion(P):
            """Per-axle speeds and front positions, Δt and h = θΔt at the parameters P."""
            speeds, x0s = motion(self.case, self.varied, P)
            v = casadi.vertcat(*[speeds[i] for i in axle_vehicle])
            x0 = casadi.vertcat(*[x0s[i] for i in axle_vehicle]) - event.axle_offsets_m
            if exact_shapes:  # the axles at the reference positions at every step
                dt = dt_ref * float(event.crossings[0].speed_m_s) / speeds[0]
            else:
                dt = dt_ref * duration(speeds, x0s) / ref_duration
            return v, x0, dt, wilson * dt

        def sx(name, *sizes):
            return [casadi.SX.sym(f"{name}{i}", *size) for i, size in enumerate(sizes)]

        Px = casadi.SX.sym("P", n_theta)
        v_x, x0_x, dt_x, h_x = axle_motion(Px)
        bh2_x, gh_x = beta * h_x * h_x, gamma * h_x

        # what depends on θ but not on the step, once per evaluation: Δt, h, the modal
        # e_j = μ + γh c_j + βh² k_j and the vehicles' A⁻¹, W A⁻¹ Wᵀ, A⁻¹ Wᵀ
        e_x = mu + gh_x * damping + bh2_x * stiffness
        effective = [c.vehicle.mass_matrix + gh_x * c.vehicle.suspension_damping
                     + bh2_x * c.vehicle.suspension_stiffness for c in event.crossings]
        a_inv_x = (casadi.diagcat(*[casadi.inv(m) for m in effective if m.shape[0]]) if nd
                   else casadi.SX(0, 0))
        blocks = [dt_x, h_x, e_x, 1 / (dx * e_x), casadi.vec(a_inv_x),
                  casadi.vec(W @ a_inv_x @ W.T if nd else casadi.SX(A, A)),
                  casadi.vec(a_inv_x @ W.T if nd else casadi.SX(0, A))]
        sizes = np.cumsum([0] + [b.numel() for b in blocks])
        constants = casadi.Function("constants", [Px], [casadi.vertcat(*blocks)])

        def unpack(C):
            dt, h, e, inv_e, a_inv, flex_v, transfer = (C[sizes[i]:sizes[i + 1]]
                                                        for i in range(len(blocks)))
            return (dt, h, e, inv_e, casadi.reshape(a_inv, nd, nd),
                    casadi.reshape(flex_v, A, A), casadi.reshape(transfer, nd, A))

        # where the axles are: time t = (n + θ)Δt of step n (n = −θ: t = 0); x0, v and a along
        # each vehicle's travel, x and the velocity dx/dt along the span
        n_x = casadi.SX.sym("n")
        t_x = (n_x + wilson) * dt_x
        x_x = travel_to_x_m(x0_x + v_x * t_x + 0.5 * accelerations * t_x * t_x, signs, span)
        on_x = _smooth_step(x_x, width) * _smooth_step(span - x_x, width)
        r_x, r_slope_x = _road_expression(event.road, x_x, span, width)
        kinematics = casadi.Function("kinematics", [n_x, Px], [
            x_x, signs * (v_x + accelerations * t_x), on_x, r_x, r_slope_x])

        # vehicles and tyre forces at t_{n+θ}
        deck, deck_slope = sx("deck", (A, A), (A, A))
        y_q0, slope_q0, y_qv0, r, r_slope, v_now = sx("a", *[(A, 1)] * 6)
        u, uv, ua = sx("u", (nd, 1), (nd, 1), (nd, 1))
        dt_s, h_s = sx("h", (1, 1), (1, 1))
        a_inv, flexibility_v, transfer = sx("m", (nd, nd), (A, A), (nd, A))
        bh2_s, gh_s = beta * h_s * h_s, gamma * h_s
        Cs, Ks = system.vehicle_damping, system.vehicle_stiffness
        u_p, uv_p = scheme.predict(u, uv, ua, h_s)
        free = -a_inv @ (Cs @ uv_p + Ks @ u_p) if nd else u
        compression0 = r + y_q0 - (W @ (u_p + bh2_s * free) if nd else 0)
        rate0 = v_now * (r_slope + slope_q0) + y_qv0 - (W @ (uv_p + gh_s * free) if nd else 0)
        flexibility = deck + flexibility_v
        response = (casadi.diag(kt) @ (bh2_s * flexibility)
                    + casadi.diag(ct) @ (bh2_s * casadi.diag(v_now) @ deck_slope
                                         + gh_s * flexibility))
        rhs = P0 + kt * compression0 + ct * rate0 + (bh2_s * kt + gh_s * ct) * (flexibility_v @ P0)
        forces = _contact_solve(casadi.SX.eye(A) + response, rhs)
        if reference.uplift:
            # the active set of the no-uplift rule, chosen smoothly from the all-in-contact
            # forces: row i of F = rhs − R F weighted by σ(F_i/s), F_i = 0 where σ = 0
            weight = 0.5 * (1 + casadi.tanh(forces / (2 * contact_width)))
            forces = _contact_solve(casadi.SX.eye(A) + casadi.diag(weight) @ response,
                                    weight * rhs)
        vehicle_new = (scheme.advance(u, uv, ua, free + transfer @ (forces - P0), dt_s) if nd
                       else (u, uv, ua))
        core = casadi.Function("contact_and_vehicles",
                               [deck, deck_slope, y_q0, slope_q0, y_qv0, r, r_slope, v_now,
                                u, uv, ua, dt_s, h_s, a_inv, flexibility_v, transfer],
                               [forces, *vehicle_new])

        # the running log-sum-exp of p·M/M_ref over the observed nodes, one per stage
        running, z = casadi.SX.sym("running", S), casadi.SX.sym("z", self.observe.size)
        lse = casadi.Function("lse", [running, z], [_log_sum_exp(running, z, sharpness)])
        if self.static_symbolic:
            # static sagging moment at t_{n+1}: the continuous beam's influence line
            # M(x, a) = min(x, a)(L − max(x, a))/L under each static axle load, every node
            t1 = (n_x + 1) * dt_x
            x1 = travel_to_x_m(x0_x + v_x * t1 + 0.5 * accelerations * t1 * t1, signs, span)
            a_row = casadi.repmat(x1.T, n_unknowns, 1)
            nodes = casadi.repmat(casadi.DM(beam.node_positions_m), 1, A)
            on1 = _smooth_step(a_row, width) * _smooth_step(span - a_row, width)
            low = _smooth_min(nodes, a_row, width)
            field = (low * (span - (nodes + a_row - low)) / span * on1) @ P0 / moment_ref
            static_lse = casadi.Function("static_lse", [running, n_x, Px], [
                _log_sum_exp(running, field, sharpness)])

        # the data of each step, and the modal shapes at the axles
        norm = math.sqrt(2 / beam.elements)
        wave = np.arange(1, K + 1) * math.pi / span
        wave_rows = casadi.DM(np.tile(wave, (A, 1)))

        def continuous_shapes(x, on):
            arg = x @ casadi.DM(wave).T                                   # (A, K)
            mask = casadi.repmat(norm * on, 1, K)
            return casadi.sin(arg) * mask, casadi.cos(arg) * mask * wave_rows

        observed = casadi.DM(np.tile(beam.node_positions_m[self.observe][:, None], (1, A)))

        def influence(x):
            """Sagging moment (N·m per N) at the observed nodes of unit loads at x: the
            continuous beam's influence line min(x_o, a)(L − max(x_o, a))/L, its kink at
            a = x_o rounded over Δx/4 (as the FD load spreads over an element), masked."""
            a_row = casadi.repmat(x.T, self.observe.size, 1)
            on = _smooth_step(a_row, width) * _smooth_step(span - a_row, width)
            low = _smooth_min(observed, a_row, width)
            return low * (span - (observed + a_row - low)) / span * on

        if exact_shapes:  # the axles' positions and the road there, at t_{n+θ} and t_{n+1}
            shapes_at, slopes_at, quasi_static_at = _fd_weights(beam, K, observed_moments, A)
            data = np.concatenate([
                np.concatenate([k.x_m, k.road_m, k.road_slope], 1).T
                for k in (system.axles_at((np.arange(steps) + t) * dt_ref) for t in (wilson, 1))])
        else:
            data = np.arange(steps, dtype=float)[None, :]

        # the step, in MX
        n_acc = 2 * S if self.static_symbolic else S
        P = casadi.MX.sym("P", n_theta)
        C = casadi.MX.sym("C", int(sizes[-1]))
        d = casadi.MX.sym("d", data.shape[0])
        s = casadi.MX.sym("s", 3 * K + 3 * nd)
        acc = casadi.MX.sym("acc", n_acc)
        q, qv, qa = s[:K], s[K:2 * K], s[2 * K:3 * K]
        u, uv, ua = s[3 * K:3 * K + nd], s[3 * K + nd:3 * K + 2 * nd], s[3 * K + 2 * nd:]
        dt, h, e, inv_e, a_inv, flexibility_v, transfer = unpack(C)
        if exact_shapes:
            x = d[:A].T
            psi, dpsi = shapes_at(x).T, slopes_at(x).T
            r, r_slope = d[A:2 * A], d[2 * A:3 * A]
            _, v_now, *_ = kinematics(0, P)
        else:
            x, v_now, on, r, r_slope = kinematics(d[0], P)
            psi, dpsi = continuous_shapes(x, on)
        # the beam under no tyre force: one division per mode
        q_p, qv_p = scheme.predict(q, qv, qa, h)
        qa_free = (-damping * qv_p - stiffness * q_p) / e
        q0, qv0 = q_p + beta * h * h * qa_free, qv_p + gamma * h * qa_free
        inv_e_rows = casadi.repmat(inv_e.T, A, 1)
        deck = (psi * inv_e_rows) @ psi.T
        deck_slope = (dpsi * inv_e_rows) @ psi.T
        forces, *vehicle_new = core(deck, deck_slope, psi @ q0, dpsi @ q0, psi @ qv0, r,
                                    r_slope, v_now, u, uv, ua, dt, h, a_inv, flexibility_v,
                                    transfer)
        load = psi.T @ forces                                     # modal loads (ψᵀF)_j
        beam_new = scheme.advance(q, qv, qa, qa_free - load * inv_e, dt)
        if exact_shapes:  # the moment at t_{n+1}, as the exact solver records it
            moment = synthesis @ beam_new[0]
            if K < n_unknowns:  # the modes above K under the tyre forces of t_{n+1}
                x1, forces1 = d[3 * A:4 * A].T, forces
                if wilson != 1:  # by the tyre law at the new state, as the batched runtime
                    psi1, dpsi1 = shapes_at(x1).T, slopes_at(x1).T
                    u1, uv1 = vehicle_new[0], vehicle_new[1]
                    law = (P0 + kt * (d[4 * A:5 * A] + psi1 @ beam_new[0] - W @ u1)
                           + ct * (v_now * (d[5 * A:] + dpsi1 @ beam_new[0])
                                   + psi1 @ beam_new[1] - W @ uv1))
                    forces1 = _softplus(law, contact_width) if reference.uplift else law
                moment += quasi_static_at(x1) @ forces1
        else:  # at t_{n+θ}: K dynamic modes plus the quasi-static rest (mode acceleration)
            q_theta = q0 - beta * h * h * load * inv_e
            moment = (synthesis @ (q_theta + load / (dx * stiffness))
                      + influence(x) @ forces / moment_ref)
        new_state = casadi.vertcat(*beam_new, *vehicle_new)
        new_acc = lse(acc[:S], moment)
        if self.static_symbolic:
            new_acc = casadi.vertcat(new_acc, static_lse(acc[S:], d[0], P))

        # the step and its tangents along θ: ∂s/∂θ and the accumulators' travel with the
        # state, ∂C/∂θ with the constants
        ds = casadi.MX.sym("ds", s.numel(), n_theta)
        dacc = casadi.MX.sym("dacc", n_acc, n_theta)
        dC = casadi.MX.sym("dC", C.numel(), n_theta)
        tangents = casadi.jtimes(casadi.vertcat(new_state, new_acc), casadi.vertcat(s, acc, P, C),
                                 casadi.vertcat(ds, dacc, casadi.DM.eye(n_theta), dC))
        step = casadi.Function("vbi_smooth_step", [
            casadi.vertcat(s, casadi.vec(ds), acc, casadi.vec(dacc)), P, C, dC, d], [
            casadi.vertcat(new_state, casadi.vec(tangents[:s.numel(), :]), new_acc,
                           casadi.vec(tangents[s.numel():, :])), P, C, dC])
        loop = step.mapaccum("vbi_smooth_loop", steps, 4, {"base": -1})

        # t = 0: beam at rest, vehicles in static equilibrium (as reference.initial_state)
        theta = casadi.MX.sym("theta", n_theta)
        if exact_shapes:
            k0 = system.axles_at(np.zeros(1))
            psi0 = shapes_at(casadi.DM(k0.x_m)).T
            r0, r0_slope = casadi.DM(k0.road_m[0]), casadi.DM(k0.road_slope[0])
            _, v0, *_ = kinematics(-wilson, theta)
        else:
            x, v0, on, r0, r0_slope = kinematics(-wilson, theta)
            psi0, _ = continuous_shapes(x, on)
        law0 = P0 + kt * r0 + ct * v0 * r0_slope
        forces0 = _softplus(law0, contact_width) if reference.uplift else law0
        parts = [casadi.DM.zeros(2 * K), -(psi0.T @ forces0) / (dx * mu)]
        if nd:
            mass = casadi.DM(system.vehicle_mass)
            parts += [casadi.DM.zeros(2 * nd), casadi.solve(mass, casadi.DM(W.T) @ (forces0 - P0))]
        state0 = casadi.vertcat(*parts)
        start = casadi.vertcat(state0, casadi.vec(casadi.jacobian(state0, theta)),
                               -1e30 * casadi.DM.ones(n_acc), casadi.DM.zeros(n_acc * n_theta))
        constants_in = constants(theta)
        data_in = casadi.MX.sym("data", *data.shape)
        final = loop(start, theta, constants_in, casadi.jacobian(constants_in, theta),
                     data_in)[0][-n_acc * (1 + n_theta):, -1]   # the accumulators, tangents

        # J_p = LSE/p, or the dynamic LSE over the static one, and its gradient
        accumulated = casadi.MX.sym("accumulated", n_acc)
        value = accumulated[:S] / (accumulated[S:] if self.static_symbolic
                                   else casadi.DM(sharpness))
        ratio = casadi.Function("ratio", [accumulated],
                                [value, casadi.jacobian(value, accumulated)])
        values, slopes = ratio(final[:n_acc])
        gradients = slopes @ casadi.reshape(final[n_acc:], n_acc, n_theta)
        return (casadi.Function("vbi_smooth_objective", [theta, data_in], [values, gradients]),
                casadi.DM(data))

    @property
    def static_symbolic(self) -> bool:
        """Whether the denominator moves with θ: the same-event static maximum of several
        vehicles; one vehicle alone has the same static maximum at every speed."""
        return self.objective == "daf" and len(self.case.event.crossings) > 1
