"""Hydraulic resonator (thesis 4.2.5.2, eqs 38-43): main piston on the cage, two nitrogen
piston accumulators with polytropic gas, both sides.

Conventions (sheet header): +y compresses oil chamber C1; nitrogen piston positions are
positive when the gas volume grows (V_gas = V3 + A2*x), which shrinks the oil volume.
Pressures gauge; the gas law is applied to absolute pressures,
P_gas + Patm = (P0 + Patm) * (V3/(V3 + A2*x))^n (eq 42). The oil volume follows the pistons
(the thesis uses the initial volume V in eq 40; the difference is below 0.1 %).
The net inflow of a chamber is its flow in minus the rate its volume grows, so C1 gains
A1*dy/dt + A2*dx1/dt (eq 38-40 with these conventions).

Each nitrogen volume's pressure is a state, integrated from eq (42) differentiated in time,
dP_gas/dt = -n (P_gas + Patm) A2 v / (V3 + A2 x), from P0 with the piston at rest at zero,
instead of being evaluated from eq (42) at every right-hand side: the same law (eq 42 is
the invariant of this rate), without the libm ``pow`` that was a sixth of the compiled
loop's time (2 per call). ``tests/sim/test_physics.py`` holds the invariant to 1e-9 with
a tight solve_ivp and to 1e-6 over a whole 6 s weld in the runner, whose local error
drifts it by about 7e-8 of the pressure per second (0.7 Pa at 6 s). Against the algebraic
form the outputs moved by at most 5.4e-6 of each channel's std (the 1.45 s golden runs)
and 5.0e-6 (a 6 s weld of the nightly benchmark's archive), well inside the runner's own
error against a Radau reference (docs/performance.md).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from lfwbatch.sim import params as P
from lfwbatch.sim.hydraulics import chamber_rate

PR1, PR2, XN1, VN1, XN2, VN2, PG1, PG2 = range(8)
N_RESONATOR = 8


@nb.njit(cache=True, inline="always")
def gas_pressure_rate(pg: float, xn: float, vn: float, p: np.ndarray) -> float:
    """dP_gas/dt [Pa/s] of a nitrogen volume at gauge pressure pg [Pa], piston at xn [m]
    moving at vn [m/s]: eq (42) differentiated, -n (P_gas + Patm) A2 vn / (V3 + A2 xn)."""
    a2 = p[P.RES_A2_M2]
    return -p[P.RES_N] * (pg + p[P.ATM_PA]) * a2 * vn / (p[P.RES_V3_M3] + a2 * xn)


@nb.njit(cache=True, inline="always")
def resonator_rates(
    x: np.ndarray, o: int, y: float, vy: float, p: np.ndarray, dx: np.ndarray
) -> float:
    """Rates of the resonator's 8 states at offset ``o``; returns the resonator load
    A1*(P1-P2) [N] that opposes +y (eq 43)."""
    a1 = p[P.RES_A1_M2]
    a2 = p[P.RES_A2_M2]
    bulk = p[P.BULK_MODULUS_PA]
    vol = p[P.RES_V_M3]
    m2 = p[P.RES_M2_KG]
    pr1 = x[o + PR1]
    pr2 = x[o + PR2]
    leak = p[P.RES_LEAK] * (pr1 - pr2)
    cav = p[P.CAV_ABS_PA]
    atm = p[P.ATM_PA]
    dx[o + PR1] = chamber_rate(
        bulk, vol - a1 * y - a2 * x[o + XN1], a1 * vy + a2 * x[o + VN1] - leak, pr1, cav, atm
    )
    dx[o + PR2] = chamber_rate(
        bulk, vol + a1 * y - a2 * x[o + XN2], -a1 * vy + a2 * x[o + VN2] + leak, pr2, cav, atm
    )
    dx[o + XN1] = x[o + VN1]
    dx[o + VN1] = a2 * (x[o + PG1] - pr1) / m2  # eq (41)
    dx[o + XN2] = x[o + VN2]
    dx[o + VN2] = a2 * (x[o + PG2] - pr2) / m2
    dx[o + PG1] = gas_pressure_rate(x[o + PG1], x[o + XN1], x[o + VN1], p)
    dx[o + PG2] = gas_pressure_rate(x[o + PG2], x[o + XN2], x[o + VN2], p)
    return a1 * (pr1 - pr2)


def gas_law(xn: float, p: np.ndarray) -> float:
    """Nitrogen pressure (gauge) [Pa] at nitrogen-piston position xn [m] by eq (42) itself:
    what the pressure states start from (any state that sets a piston's position must set
    its gas pressure by it)."""
    v3 = p[P.RES_V3_M3]
    p0_abs = p[P.RES_P0_PA] + p[P.ATM_PA]
    return float(p0_abs * (v3 / (v3 + p[P.RES_A2_M2] * xn)) ** p[P.RES_N] - p[P.ATM_PA])


def resonator_initial(p: np.ndarray) -> np.ndarray:
    """Oil at the pre-charge, nitrogen pistons at rest at zero, the gas on eq (42) there:
    the gas balances the oil."""
    x = np.zeros(N_RESONATOR)
    x[PR1] = x[PR2] = p[P.RES_P0_PA]
    x[PG1], x[PG2] = gas_law(x[XN1], p), gas_law(x[XN2], p)
    return x
