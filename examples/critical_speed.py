"""The critical influential speed (CIS) of the paper truck on the paper's 15 m bridge.

    python examples/critical_speed.py

A coarse batched sweep of 30–60 m/s brackets the resonance peaks of the DAF, a CasADi
derivative refines each, and each refined speed is checked by an exact run (the batched runtime
with every mode), all on every core (README, "Critical speed"). Prints the CIS, its DAF and
COP, every local maximum and what the search cost.
"""

from pathlib import Path

import vbigen

case = vbigen.Case.from_toml(Path(__file__).parent / "paper-truck-15m.toml")
found = vbigen.critical_speed(case, vehicle=1, v_min=30.0, v_max=60.0)
print(f"CIS {found.cis:.3f} m/s: DAF {found.objective:.5f}, COP x/L = {found.cop:.3f}")
print("local maxima (m/s: DAF): " + ", ".join(f"{v:.2f}: {daf:.4f}"
                                             for v, daf in found.local_maxima))
print(f"{found.simulations} simulations, {found.gradient_evaluations} gradient evaluations, "
      f"{found.wall_s:.1f} s")
