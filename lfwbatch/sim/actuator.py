"""Double-ended equal-area actuator (thesis 4.2.4, eqs 32-36).

Chamber C1 grows with +y. The thesis's 2*Q1 (two identical valves) is the sum of the two
valves' flows here, so valves A and B may differ. Cross-piston leakage is laminar
(c*(P1-P2)); cross-port bleed follows the orifice law (c1*sqrt(P1-P2), signed). Volumes
follow the piston (V1 = V0 + A*y) rather than the thesis's fixed initial volumes.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from lfwbatch.sim import params as P
from lfwbatch.sim.hydraulics import chamber_rate, end_stop_force, signed_sqrt


@nb.njit(cache=True, inline="always")
def actuator_pressure_rates(
    y: float, vy: float, p1: float, p2: float, q1: float, q2: float, p: np.ndarray
) -> tuple[float, float]:
    """dP1/dt, dP2/dt [Pa/s], eqs (33)-(36); q1 flows into C1, q2 out of C2 [m^3/s]."""
    a = p[P.ACT_AREA_M2]
    v0 = p[P.ACT_V0_M3]
    bulk = p[P.BULK_MODULUS_PA]
    leak = p[P.ACT_LEAK] * (p1 - p2)
    if p[P.ACT_BLEED] != 0.0:  # Table 5: 0; skipping the root saves 5 % of the run
        leak += p[P.ACT_BLEED] * signed_sqrt(p1 - p2, p[P.DP_REG_PA])
    cav = p[P.CAV_ABS_PA]
    atm = p[P.ATM_PA]
    dp1 = chamber_rate(bulk, v0 + a * y, q1 - a * vy - leak, p1, cav, atm)
    dp2 = chamber_rate(bulk, v0 - a * y, -q2 + a * vy + leak, p2, cav, atm)
    return dp1, dp2


@nb.njit(cache=True, inline="always")
def actuator_force(y: float, vy: float, p1: float, p2: float, p: np.ndarray) -> float:
    """Net hydraulic force on the piston [N]: (P1-P2)*A (eq 32) plus the end cushions beyond
    the working stroke and the actuator's Coulomb seal friction (Table 5: 0)."""
    cushion = end_stop_force(y, vy, p[P.ACT_HALF_STROKE_M], p[P.BUFFER_K], p[P.BUFFER_C])
    force = (p1 - p2) * p[P.ACT_AREA_M2] + cushion
    if p[P.ACT_COULOMB_N] != 0.0:  # Table 5: 0; tanh is a tenth of the run's cost
        force -= p[P.ACT_COULOMB_N] * np.tanh(vy / 1e-3)
    return force
