"""One step of a batch of scenarios of one structure (eqs 12–15, 19–24), vectorised over the
scenarios; the vehicle slots' layout, (DOFs, axles) of each, is data.

The beam is in its modal basis (``Beam.modal_shapes``, modal mass μ: the sine basis on the
simple span), here its first J modes, each a one-DOF system μ q̈_j + c_j q̇_j + k_j q_j = −p_j
under the modal load p = ψᵀF/Δx. Between two contact solves the step is linear: each part's
state s = [x, ẋ, ẍ] goes to t_{n+1} as s' = Φ s + Γ f (``Scheme.transition``), so ``prepare``
builds Φ, Γ and the prediction under f = 0 once per step length: 3×3 per mode, 3d×3d per
vehicle slot. The tyre forces then solve a small system per scenario,

    F = max(0, P0 + kt Δ + ct Δ̇),  Δ, Δ̇ linear in F through the deck's modal flexibility
    G_ik = Σ_j ψ_ij ψ_kj / (Δx e_j), e_j = μ + γh c_j + βh² k_j, and each vehicle's W A⁻¹ Wᵀ,

by a fixed point preconditioned with the vehicles' exact part (the deck's part is small: a
light tyre on a heavy deck), or by an exact primal active set (semi-smooth Newton) where a
tyre lifts off or the fixed point does not contract enough. A moving mass (eqs 4–5) adds
m a to its axle's force, a = ψ·q̈_θ (+ 2vψ'·q̇_θ + v²κ·q_θ + v̇ψ'·q_θ where convective, κ_j the
moment stencil's curvature of mode j at the axle, interpolated like ψ): linear in F through
the same modal response, so it joins the same system as one more row of the deck's part, and
it never lifts off. The batch is the leading axis of every array; forces in N (pressing on the
deck), displacements in m (upward), SI units.

A scenario's arithmetic does not depend on the others of its batch: its own fixed-point
rounds, and no product whose rows change with what the others need.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MAX_ACTIVE_SET_ITERATIONS = 30
FIXED_POINT_RTOL = 1e-10
"""The fixed point for the tyre forces runs until its error bound ρⁿ⁺¹ (ρ ≥ ‖V⁻¹ D‖∞, the
deck's share D of the contact system) is below this fraction of the largest force: far below
the time step's error."""
FIXED_POINT_MAX_CONTRACTION = 0.05
"""Scenarios whose bound ρ exceeds this get the exact solve instead (a light tyre on a heavy
deck keeps ρ far below it)."""


def _apply(matrix, vector):
    """Batched matrix–vector product: (B, m, n) by (B, n)."""
    return np.matmul(matrix, vector[..., None])[..., 0]


def _joined(parts):
    """The slots' parts (..., B, A_s) side by side: (..., B, A)."""
    return parts[0] if len(parts) == 1 else np.concatenate(parts, axis=-1)


def _modal_load(psi, forces):
    """Σ_a ψ_aj F_a: (B, A, J) and (B, A) to (B, J)."""
    return np.matmul(forces[:, None, :], psi)[:, 0]


@dataclass(frozen=True)
class Masses:
    """The moving masses of a structure (eqs 4–5), whose axles follow the deck."""

    inertial: np.ndarray     # (A,) bool: the axle carries a moving mass
    convective: np.ndarray   # (A,) bool: with the convective terms of eq 5

    def acceleration(self, psi, dpsi, kappa, v, accel, q, q_rate, q_acc):
        """a (B, A) in m/s², upward, of each axle's mass from the modes' [q, q̇, q̈] (B, J)
        and their curvatures κ (B, A, J) at the axles (1/m², None without convective masses);
        zero on the axles without a mass (their masses m are zero)."""
        a = _apply(psi, q_acc)
        if self.convective.any():
            travel = (2 * v * _apply(dpsi, q_rate) + v * v * _apply(kappa, q)
                      + accel * _apply(dpsi, q))
            a = a + np.where(self.convective, travel, 0.0)
        return a


class BatchStep:
    """The step of one structure: vehicle slots of (DOFs, axles), in the event's order, and
    its moving masses, if any."""

    def __init__(self, slots: tuple[tuple[int, int], ...], masses: Masses | None = None):
        self.masses = masses
        self.slots = tuple(slots)
        ends = np.cumsum([0] + [axles for _, axles in self.slots])
        #: the axles of each slot in the stacked forces
        self.axles = [slice(int(a), int(b)) for a, b in zip(ends[:-1], ends[1:], strict=True)]
        self.n_axles = int(ends[-1])

    def predicted(self, rates: bool) -> int:
        """Rows of the modes' prediction the step reads: q_θ, with ``rates`` q̇_θ, and with
        moving masses all three, q_θ, q̇_θ, q̈_θ."""
        return 3 if self.masses is not None else 1 + rates

    def prepare(self, scheme, h, dt, dx, mu, c, k, kt, ct, vehicles, P0, rates,
                effective=False):
        """Constants of a step length: the transitions of the modes (f = −p) and of each
        vehicle slot (f = Wᵀ(F − P0)), each stacked under its prediction (the modes' rows of
        ``predicted``, the wheels' W u_θ under f = 0, and their rates apart when ``rates``: some
        tyre of the batch has a damper or a mass is convective), and the contact system's exact
        vehicle part V = I + a H, a = kt βh² + ct γh, H = W A⁻¹ Wᵀ (with its inverse).

        h, dt and mu are (B, 1), c and k (B, J), kt, ct and P0 (B, A), dx the element (m);
        ``vehicles`` holds (M, C_s, K_s, W) of each slot. With ``effective`` each slot's
        accelerations at t_{n+θ} under f = 0 (the prediction's last d rows, d × 3d) and A⁻¹
        are kept too ("effective", for ``batched_step_kernel.pack``).
        """
        B, J = k.shape
        Phi, Gamma, predict, _ = scheme.transition(
            np.broadcast_to(mu, (B, J)).reshape(-1, 1, 1), c.reshape(-1, 1, 1),
            k.reshape(-1, 1, 1), np.repeat(h, J, axis=0)[..., None],
            np.repeat(dt, J, axis=0)[..., None])

        def per_mode(m):  # (B·J, rows, columns) → (B, rows, columns, J)
            return m.reshape(B, J, m.shape[1], m.shape[2]).transpose(0, 2, 3, 1)

        beam = np.concatenate([predict[:, :self.predicted(rates)], Phi], axis=1)
        flexibility = np.zeros((B, self.n_axles, self.n_axles))
        slots, kept = [], []
        for (dofs, _), axles, (M, Cs, Ks, W) in zip(self.slots, self.axles, vehicles,
                                                     strict=True):
            Phi_s, Gamma_s, predict_s, inverse = scheme.transition(M, Cs, Ks, h[..., None],
                                                                   dt[..., None])
            Wt = np.swapaxes(W, 1, 2)
            flexibility[:, axles, axles] = W @ inverse @ Wt
            # the wheels' rates apart, so that the other rows' products do not depend on them
            slots.append((np.concatenate([W @ predict_s[:, :dofs], Phi_s], axis=1),
                          W @ predict_s[:, dofs:2 * dofs] if rates else None, Gamma_s @ Wt))
            kept.append((predict_s[:, 2 * dofs:], inverse))
        bh2, gh = scheme.beta * h * h, scheme.gamma * h
        a = kt * bh2 + ct * gh
        inverse = np.linalg.inv(np.eye(self.n_axles) + a[..., None] * flexibility)
        return {**({"effective": kept} if effective else {}),
                "beam": (np.ascontiguousarray(per_mode(beam)), -per_mode(Gamma)[:, :, 0]),
                "slots": slots, "scaled": dx * (mu + gh * c + bh2 * k), "a": a, "b": ct * bh2,
                "bh2": bh2, "gh": gh,
                "flexibility": flexibility,
                "inverse": inverse, "inverse_norm": np.abs(inverse).sum(axis=2).max(axis=1),
                "rhs": P0 + a * np.einsum("bak,bk->ba", flexibility, P0)}

    def wheel_motion(self, vehicles, slots, derivative):
        """Wheel displacements W u (``derivative`` 0) or velocities W u̇ (1), (..., B, A), from
        the slots' states [u, u̇, ü] (..., B, 3d)."""
        return _joined([_apply(W, state[..., dofs * derivative:dofs * (derivative + 1)])
                        for (dofs, _), (*_, W), state in zip(self.slots, vehicles, slots,
                                                             strict=True)])

    def axle_forces(self, P0, kt, ct, uplift, vehicles, kinematics, state, mass=None,
                    accel=None):
        """F = P0 + kt Δ + ct Δ̇ + m a (eqs 15, 4–5) at the state's time, with F ≥ 0 where
        ``uplift`` (B, A) (tyres that may lift off). ``kinematics`` is (ψ, ψ', v, r, r', κ) of
        the axles: ψ' is None when no tyre has a damper and no mass is convective (the rates are
        not needed), κ None without convective masses; ``mass`` (B, A) and ``accel`` (B, A,
        d²x/dt² of the axles) are given when the structure has moving masses. The state and
        the kinematics may have steps ahead of the scenario axis (a chunk's)."""
        psi, dpsi, v, r, r_slope, kappa = kinematics
        beam, slots = state
        q, q_rate, q_acc = (beam[..., row, :] for row in range(3))
        force = P0 + kt * (r + _apply(psi, q) - self.wheel_motion(vehicles, slots, 0))
        if dpsi is not None:
            force = force + ct * (v * (r_slope + _apply(dpsi, q)) + _apply(psi, q_rate)
                                  - self.wheel_motion(vehicles, slots, 1))
        if self.masses is not None:
            force = force + mass * self.masses.acceleration(psi, dpsi, kappa, v, accel, q,
                                                            q_rate, q_acc)
        return np.where(uplift, np.maximum(force, 0.0), force)

    def initial_state(self, dx, mu, P0, kt, ct, uplift, vehicles, kinematics, mass=None,
                      accel=None):
        """t = 0: the beam at rest, the vehicles in static equilibrium (zero DOFs),
        accelerations from the equations of motion under the initial axle forces (the
        moving masses share the deck's). Returns the state and F."""
        B, J = kinematics[0].shape[0], kinematics[0].shape[2]
        slots = [np.zeros((B, 3 * dofs)) for dofs, _ in self.slots]
        state = (np.zeros((B, 3, J)), slots)
        forces = self.axle_forces(P0, kt, ct, uplift, vehicles, kinematics, state, mass, accel)
        if self.masses is not None:  # F = F(q̈ = 0) + m ψ·q̈, μ q̈ = −ψᵀF/Δx: solved for F
            psi = kinematics[0]
            coupling = mass[:, :, None] * (psi @ np.swapaxes(psi, 1, 2)) / (dx * mu[:, :, None])
            forces = np.linalg.solve(np.eye(self.n_axles) + coupling, forces[..., None])[..., 0]
        state[0][:, 2] = -_modal_load(kinematics[0], forces) / (dx * mu)
        excess = forces - P0
        for (dofs, _), axles, (M, *_, W), slot in zip(self.slots, self.axles, vehicles, slots,
                                                      strict=True):
            slot[:, 2 * dofs:] = np.linalg.solve(
                M, _apply(np.swapaxes(W, 1, 2), excess[:, axles])[..., None])[..., 0]
        return state, forces

    def step(self, prepared, state, kinematics, P0, kt, ct, dx, uplift, contacts, rounds,
             mass=None, accel=None):
        """Advance the batch from t_n to t_{n+1}: the axle forces at t_{n+θ}, then
        s' = Φ s + Γ f.

        ``state`` is (beam, slots): the modes' [q, q̇, q̈] (B, 3, J) and each slot's
        [u, u̇, ü] (B, 3d); ``kinematics`` is (ψ, ψ', v, r, r', κ) of the axles at t_{n+θ}, as
        in ``axle_forces``; ``contacts(rows)`` the contact set of scenarios ``rows`` (R, A) to
        start from where the exact solve is needed (called only then); ``rounds`` the fixed
        point's at this step (``fixed_point_rounds``); ``mass`` and ``accel`` as in
        ``axle_forces``. Returns the new state, the forces at t_{n+θ} and the iterations.
        """
        beam, slots = state
        psi, dpsi, v, r, r_slope, kappa = kinematics
        operator, Gamma = prepared["beam"]
        # the beam and the vehicles at t_{n+θ} under F = P0 (Δ0, and Δ̇0), and their free
        # steps
        free = np.einsum("bklj,blj->bkj", operator, beam)
        rows = self.predicted(dpsi is not None)
        moved = [_apply(main, slot) for (main, _, _), slot in zip(prepared["slots"], slots,
                                                                   strict=True)]
        w0 = _joined([m[:, :axles] for m, (_, axles) in zip(moved, self.slots, strict=True)])
        rhs = prepared["rhs"] + kt * (r + _apply(psi, free[:, 0]) - w0)
        if dpsi is not None:  # tyre dampers
            wd0 = _joined([_apply(wheel_rates, slot) for (_, wheel_rates, _), slot in
                           zip(prepared["slots"], slots, strict=True)])
            rhs = rhs + ct * (v * (r_slope + _apply(dpsi, free[:, 0])) + _apply(psi, free[:, 1])
                              - wd0)
        masses = None
        if self.masses is not None:  # m a of the free modes; the forces' share is the deck's
            rhs = rhs + mass * self.masses.acceleration(psi, dpsi, kappa, v, accel, free[:, 0],
                                                        free[:, 1], free[:, 2])
            masses = (self.masses, mass, accel)
        forces, iterations = contact_forces(prepared, rhs, kinematics, uplift, contacts, rounds,
                                            masses)
        # then to t_{n+1} (eqs 22–24)
        beam = free[:, rows:] + Gamma * (_modal_load(psi, forces) / dx)[:, None, :]
        excess = forces - P0
        slots = [m[:, n:] + _apply(transfer, excess[:, axles])
                 for m, (_, n), axles, (_, _, transfer) in zip(moved, self.slots, self.axles,
                                                               prepared["slots"], strict=True)]
        return (beam, slots), forces, iterations


def active_set(response, rhs, uplift, active):
    """Solve F = rhs − Z F on the axles in contact (Z: ``response``), F = 0 on the others.

    Without uplift every axle is in contact and one solve suffices; with it (``uplift``
    (B, A): the tyres that may lift off) the contact set is updated from the trial forces until
    it stops changing (primal active set), the semi-smooth Newton iteration for
    F = max(0, rhs − Z F). Returns the forces and the iterations of each scenario.
    """
    B, A = rhs.shape
    eye = np.eye(A)
    active = np.where(uplift, active, True)
    iterations = np.zeros(B, int)
    forces = np.empty_like(rhs)
    rows = np.arange(B)  # the scenarios still pending; all of them in the first round
    b = slice(None)
    while True:
        a, Z, f = active[b], response[b], rhs[b]
        if a.all():  # every tyre in contact: the plain system
            trial = np.linalg.solve(eye + Z, f[..., None])[..., 0]
        else:
            matrix = np.where(a[:, :, None], eye + Z, eye)
            trial = np.linalg.solve(matrix, np.where(a, f, 0.0)[..., None])[..., 0]
        forces[b] = trial
        iterations[b] += 1
        lift = uplift[b]
        if not lift.any():
            return forces, iterations
        linear = f - np.einsum("bak,bk->ba", Z, trial)
        new = np.where(lift, np.where(a, trial > 0, linear > 0), True)
        settled = (new == a).all(axis=1) | (iterations[b] > MAX_ACTIVE_SET_ITERATIONS)
        active[b] = new
        rows = rows[~settled]
        if not rows.size:
            return forces, iterations
        b = rows


def _deck_coefficients(prepared, v, masses):
    """c0, c1, c2 of the deck's part of the contact system (``contact_forces``), broadcast
    against v (..., B, A); c1 None without rates, c2 None without convective masses."""
    a = prepared["a"]
    c0, c1, c2 = a, None if v is None else prepared["b"] * v, None
    if masses is not None:
        info, mass, accel = masses
        c0 = a + mass
        if info.convective.any():
            bh2, gh = prepared["bh2"], prepared["gh"]
            moving = np.where(info.convective, mass, 0.0)
            c1 = (0.0 if c1 is None else c1) + moving * (2 * gh * v + bh2 * accel)
            c2 = moving * bh2 * v * v
    return c0, c1, c2


def fixed_point_rounds(prepared, kinematics, masses=None):
    """Each scenario's rounds n of the fixed point of ``contact_forces`` and whether it may
    use it at all, from its bound ρ = ‖V⁻¹‖∞ ‖D‖∞ of the modes under the axles: the least n
    with ρⁿ⁺¹ ≤ FIXED_POINT_RTOL where ρ ≤ FIXED_POINT_MAX_CONTRACTION. ``kinematics`` as in
    ``BatchStep.axle_forces``, for any steps ahead of the scenario axis (a chunk of steps of one
    step length: ``prepared`` is theirs); ``masses`` (Masses, m, v̇) as in ``contact_forces``.
    Returns the rounds (float) and the mask, (..., B) each."""
    psi, dpsi, v, _, _, kappa = kinematics
    scaled = prepared["scaled"]
    c0, c1, c2 = _deck_coefficients(prepared, v, masses)
    size = np.abs(psi)
    column = np.einsum("...an->...n", size) / scaled     # Σ_k |ψ_kj| / (Δx e_j)
    bound = np.abs(c0) * _apply(size, column)
    if c1 is not None:
        bound = bound + np.abs(c1) * _apply(np.abs(dpsi), column)
    if c2 is not None:
        bound = bound + np.abs(c2) * _apply(np.abs(kappa), column)
    contraction = prepared["inverse_norm"] * bound.max(axis=-1)
    iterative = contraction <= FIXED_POINT_MAX_CONTRACTION
    # each scenario's own number of rounds, so that its forces do not depend on its batch
    converging = iterative & (contraction > 0.0)
    rounds = np.where(converging, np.ceil(np.log(FIXED_POINT_RTOL) / np.log(
        np.where(converging, contraction, 0.5))) - 1, 0.0)
    return rounds, iterative


def contact_forces(prepared, rhs, kinematics, uplift, contacts, rounds, masses=None):
    """The axle forces at t_{n+θ}: F = rhs − (V − I + D) F, and F ≥ 0 where ``uplift``, with
    the vehicles' part V = I + a H and the deck's D F = Σ_j o_aj (ψᵀF)_j/(Δx e_j), o = c0 ψ +
    c1 ψ' + c2 κ: c0 = a (+ m), c1 = b v (+ m(2γh v + βh² v̇)), c2 = m βh² v², the masses'
    terms on the axles they ride (``masses``: (Masses, m, v̇)), the convective ones on
    theirs; ``kinematics`` as in ``BatchStep.axle_forces``.

    First every tyre in contact, by the fixed point F ← V⁻¹ (rhs − D F) from F = V⁻¹ rhs: its
    error after n rounds is at most ρⁿ⁺¹ of F, so each scenario runs its own n of ``rounds``
    (``fixed_point_rounds``: the rounds and where the fixed point may be used). Scenarios
    where it may not, and those where a tyre that may lift off pulls, get the exact active set
    of ``active_set`` (from their contact set ``contacts(rows)``, called only then). Returns
    the forces and the contact-set iterations of each scenario.
    """
    psi, dpsi, v, _, _, kappa = kinematics
    inverse, a, scaled = prepared["inverse"], prepared["a"], prepared["scaled"]
    c0, c1, c2 = _deck_coefficients(prepared, v, masses)
    rounds, iterative = rounds

    def deck(forces):  # D F through the modal loads
        m = _modal_load(psi, forces) / scaled
        out = c0 * _apply(psi, m)
        if c1 is not None:
            out = out + c1 * _apply(dpsi, m)
        return out if c2 is None else out + c2 * _apply(kappa, m)

    forces = _apply(inverse, rhs)
    for round_ in range(int(rounds.max(initial=0.0))):
        going = rounds > round_
        forces = np.where(going[:, None], _apply(inverse, rhs - deck(forces)), forces)
    iterations = np.ones(len(rhs), int)
    exact = ~iterative | (uplift & (forces <= 0)).any(axis=1)
    if exact.any():
        rows = np.flatnonzero(exact)
        spread = np.swapaxes(psi[rows] / scaled[rows, None, :], 1, 2)
        deck_part = psi[rows] @ spread
        if masses is None:
            response = a[rows, :, None] * (deck_part + prepared["flexibility"][rows])
        else:
            response = (c0[rows, :, None] * deck_part
                        + a[rows, :, None] * prepared["flexibility"][rows])
        if c1 is not None:
            response = response + c1[rows, :, None] * (dpsi[rows] @ spread)
        if c2 is not None:
            response = response + c2[rows, :, None] * (kappa[rows] @ spread)
        forces[rows], iterations[rows] = active_set(response, rhs[rows], uplift[rows],
                                                    contacts(rows))
    return forces, iterations
