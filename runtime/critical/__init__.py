"""Critical speeds: the speed (or congestion event) that maximises the DAF (DESIGN §1.5, CIS).

``speed.critical_speed(case, vehicle, v_min, v_max)`` finds the speed of one vehicle of a case
that maximises ``daf`` or ``daf_single``; ``event.worst_event(case, varied)`` does the same over
one to three of (speeds, initial spacing) of a congestion case. ``variation`` holds the varied
quantities, the cases they make and their runs, ``objective`` the smooth CasADi objective,
``workers`` the processes the pieces of a search run on. SI units throughout (m, m/s, s, N·m).

Method.

1. *Bracketing.* DAF against speed is a sequence of resonance peaks (the axle spacings and
   the crossing time against the beam's periods), a few m/s apart: a gradient method started
   anywhere finds only the nearest. A coarse grid (1 m/s by default, half the points of the
   paper's 0.5 m/s grid), run with the case's own Δt rule on the batched runtime with every
   mode (``variation.exact_case``: the reference solver's discrete model, a batch at a time),
   samples every peak; each of its best few local maxima and its two neighbours form a bracket.
2. *A smooth objective in CasADi.* The time loop is the batched runtime's step (the beam in its
   sine basis, the vehicles' effective matrices, the small contact system of the tyre forces)
   written once in CasADi and repeated by ``Function.mapaccum``; each step also carries the
   derivative of its state with respect to the varied quantities (forward mode), so one run of
   the loop gives the objective and its gradient, with no record of the loop and no reverse
   graph to build. The step count is that of the case's rule at the reference point and stays
   fixed, while Δt follows the crossing time, so the graph is smooth in the speed. Two
   non-smooth operations are smoothed, for the gradient only: the maximum over steps and nodes
   becomes the log-sum-exp (1/p) log Σ exp(p M/M_ref), at most log(count)/p above the maximum
   (one accumulator per sharpness p of the refinement, all in the same run); the no-uplift
   switch F = max(0, ·) becomes a logistic weight σ(F/s), s = 1e-3 of the largest static axle
   load, on each axle's row of the contact system (a smoothly chosen active set).
   With one vehicle, x = x0 + n (v Δt) puts the axles at the same positions at every step
   whatever the speed, so the graph keeps the FD model's load and deflection weights (the
   linear interpolation of the nodal sine shapes at the axles' positions): its first 100
   modes are dynamic and the others follow the tyre forces statically (mode acceleration, the
   batched runtime's ``solver.modes``, whose discrete model it then is): the node-passing of
   the FD loads excites the first few tens, and the modes up to 100 still move the peak a
   little under Wilson-θ, whose numerical damping keeps the high modes off their static
   response. With several vehicles the
   positions of one at a step move with another's speed; the graph then uses the continuous
   shapes sin(jπx/L) at the axles, masked to [0, L] by a smooth step of width Δx/4 (which the
   FD load interpolation approximates), 30 dynamic modes and the others quasi-static (the
   static moment by the continuous influence line, its kink rounded over Δx/4) — an
   approximation of the FD model, for the gradient only. The moment is observed at the nodes
   within 0.1 L of the points of maximum (COPs) of the brackets' grid runs.
3. *Refinement.* In a bracket a safeguarded secant iteration seeks d(objective)/dv = 0: the
   secant of the last two derivatives gives the next speed, bisection of the interval where
   the derivative changes sign replaces a step that leaves it, the bracket bounds it. The
   sharpness grows stage by stage, each stage searching a narrower interval around the last
   one's answer: at large p the maximum over steps and nodes has a kink wherever its argmax
   moves, so the smoothest stage locates the peak and the sharper ones polish it (p = 1e3,
   1e4, 1e5 with the FD shapes; 1e2 and 1e3 with the continuous ones, whose positions at the
   steps shift with the speed, so their derivative is smooth only while the log-sum-exp spans
   many steps). J_p falls as p grows and exceeds the maximum by at most log(count)/p, so a
   bracket whose smooth maximum is below what the best bracket of its worker reached is not
   sharpened further. In a box of speeds and spacing, L-BFGS-B maximises the same objective
   within the grid cell around each start (bounds handled by projection), stage by stage.
4. *Exact check.* Every refined point is run on the batched runtime with every mode (as the
   grid); the objective reported is that value. A refined point that the exact run finds
   below its bracket's best grid point is replaced by that grid point.

Both cores (``workers.Workers``): the grid runs in one batch per worker process, and the
brackets (or starts) are dealt to the workers, the best alone on the first, each worker
building one smooth objective for its share, refining it and checking its points in one batch.
The workers are forked from the calling process, which keeps the case in memory.

Cost: the grid plus one simulation per bracket; the refinement costs gradient evaluations,
each about one more run of the loop, no simulations.
"""
