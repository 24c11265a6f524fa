"""Four-stage servo valve (thesis 4.2.3, eqs 6-31): pilot, 3rd stage, 4th stage, analog loops.

One valve's state is 12 numbers (offsets below): the pilot's delay (2nd-order Pade) and
spool, the 3rd-stage spool with its two end chambers, the 4th-stage spool with its two end
chambers. The same ``spool_stage`` serves the 3rd and 4th stages; the two valves A and B
are two slices of the state vector with the same code, each reading its own block of the
parameter vector (``q``: :data:`lfwbatch.sim.params.VALVE_A_PARAMS` or ``VALVE_B_PARAMS``),
so they may differ.

The 3rd stage's metered flows saturate at the sheet's ``third_stage.body_saturation_flow``
(Table 4: 1000 l/min, not reached in normal welds; the clip leaves smaller flows unchanged).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from lfwbatch.sim import params as P
from lfwbatch.sim.hydraulics import clip, effective_bulk, end_stop_force, four_way_flows

PADE1, PADE2, XS, VS, X3, V3, P31, P32, X4, V4, P41, P42 = range(12)
N_VALVE = 12


@nb.njit(cache=True, inline="always")
def pilot(z1: float, z2: float, xs: float, vs: float, drive: float, p: np.ndarray, q: int):
    """Pilot two-stage valve, eqs (6)-(7): delay e^{-sD} (2nd-order Pade) then
    (s/wn)^2 + 2*zeta*s/wn + 1. ``drive`` and the spool xs are normalised to +-1; ``q`` is
    the valve's parameter block.

    Returns (dz1, dz2, dxs, dvs).
    """
    a1 = 6.0 / p[q + P.PILOT_DELAY_S]
    a0 = a1 * a1 / 3.0  # 12/D^2
    delayed = drive - 2.0 * a1 * z2  # Pade: (s^2 - a1 s + a0)/(s^2 + a1 s + a0)
    wn = p[q + P.PILOT_WN]
    dvs = wn * wn * (delayed - xs) - 2.0 * p[q + P.PILOT_ZETA] * wn * vs
    return z2, -a0 * z1 - a1 * z2 + drive, vs, dvs


#: Offsets (in a valve's block) of the entries the pilot's linear block depends on.
PILOT_PARAMS = (P.PILOT_DELAY_S, P.PILOT_WN, P.PILOT_ZETA)


def pilot_matrix(p: np.ndarray, q: int = P.VALVE_A_PARAMS) -> tuple[np.ndarray, np.ndarray]:
    """The pilot of :func:`pilot` as a linear system: d(z1, z2, xs, vs)/dt = A z + b*drive.

    Returns (A [4x4, 1/s], b [4]), read off :func:`pilot` itself (its rates at unit states
    and at unit drive); b[PADE2] = 1, so the drive is the Pade state's rate minus its row of
    A z. The runner integrates this block exactly (:mod:`lfwbatch.sim.integrate`); ``q``
    is the valve's parameter block.
    """
    unit = np.eye(4)
    a = np.array([pilot(*unit[j], 0.0, p, q) for j in range(4)]).T
    b = np.array(pilot(0.0, 0.0, 0.0, 0.0, 1.0, p, q))
    return a, b


@nb.njit(cache=True, inline="always")
def spool_stage(
    q_in1: float,
    q_out2: float,
    x: float,
    v: float,
    pc1: float,
    pc2: float,
    area: float,
    mass: float,
    v_half: float,
    leak: float,
    visc: float,
    half_stroke: float,
    stop_k: float,
    stop_c: float,
    bulk: float,
    cav_abs: float,
    atm: float,
):
    """A hydraulically driven spool with two end chambers, eqs (12)-(16) / (22)-(26).

    ``q_in1`` flows into end chamber 1, ``q_out2`` out of end chamber 2 [m^3/s]. Chamber 1
    grows with +x. The chambers' B/V (eqs 12-15 as :func:`~lfwbatch.sim.hydraulics.chamber_rate`)
    and the acceleration share one division. Returns (dx, dv, dpc1, dpc2).
    """
    leakage = leak * (pc1 - pc2)
    v1 = v_half + area * x
    v2 = v_half - area * x
    inv = 1.0 / (v1 * v2 * mass)
    b1 = effective_bulk(bulk, pc1, cav_abs, atm) * mass * inv  # B/V1
    b2 = effective_bulk(bulk, pc2, cav_abs, atm) * mass * inv  # B/V2
    dpc1 = b1 * v2 * (q_in1 - area * v - leakage)
    dpc2 = b2 * v1 * (-q_out2 + area * v + leakage)
    force = (pc1 - pc2) * area - visc * v + end_stop_force(x, v, half_stroke, stop_k, stop_c)
    return v, force * (v1 * v2 * inv), dpc1, dpc2


@nb.njit(cache=True, inline="always")
def valve_rates(
    x: np.ndarray,
    o: int,
    q: int,
    servo_drive: float,
    p1: float,
    p2: float,
    ps: float,
    p: np.ndarray,
    dx: np.ndarray,
) -> tuple[float, float]:
    """Rates of one valve's 12 states at offset ``o`` with its parameters at block ``q``;
    returns its actuator flows (q1 into C1, q2 out of C2) [m^3/s]. ``servo_drive`` is the
    normalised 4th-stage spool demand."""
    pr = p[P.RETURN_PA]
    reg = p[P.DP_REG_PA]
    bulk = p[P.BULK_MODULUS_PA]
    cav = p[P.CAV_ABS_PA]
    atm = p[P.ATM_PA]
    s3 = p[q + P.S3_M]
    s4 = p[q + P.S4_M]
    inv34 = 1.0 / (s3 * s4)
    x3 = x[o + X3] * s4 * inv34  # normalised spool positions x/S
    x4 = x[o + X4] * s3 * inv34
    # analog loops: 4th-stage position loop -> 3rd-stage demand -> 3rd-stage loop -> pilot drive
    demand3 = clip(p[P.KP4_1_M] * (servo_drive * s4 - p[q + P.LVDT4] * x[o + X4]), 1.0)
    drive = clip(p[P.KP3] * (demand3 - x3), 1.0)
    dx[o + PADE1], dx[o + PADE2], dx[o + XS], dx[o + VS] = pilot(
        x[o + PADE1], x[o + PADE2], x[o + XS], x[o + VS], drive, p, q
    )
    qs1, qs2 = four_way_flows(
        p[q + P.KV_PILOT], clip(x[o + XS], 1.0), x[o + P31], x[o + P32], ps, pr, reg
    )
    dx[o + X3], dx[o + V3], dx[o + P31], dx[o + P32] = spool_stage(
        qs1,
        qs2,
        x[o + X3],
        x[o + V3],
        x[o + P31],
        x[o + P32],
        p[q + P.A3_M2],
        p[q + P.M3_KG],
        p[q + P.V3_M3],
        p[q + P.LEAK3],
        p[q + P.B3],
        s3,
        p[q + P.STOP3_K],
        p[q + P.STOP3_C],
        bulk,
        cav,
        atm,
    )
    qt1, qt2 = four_way_flows(p[q + P.KV3], clip(x3, 1.0), x[o + P41], x[o + P42], ps, pr, reg)
    q_sat = p[q + P.Q3_SAT]
    dx[o + X4], dx[o + V4], dx[o + P41], dx[o + P42] = spool_stage(
        clip(qt1, q_sat),
        clip(qt2, q_sat),
        x[o + X4],
        x[o + V4],
        x[o + P41],
        x[o + P42],
        p[q + P.A4_M2],
        p[q + P.M4_KG],
        p[q + P.V4_M3],
        p[q + P.LEAK4],
        p[q + P.B4],
        s4,
        p[q + P.STOP4_K],
        p[q + P.STOP4_C],
        bulk,
        cav,
        atm,
    )
    return four_way_flows(p[q + P.KV4], clip(x4, 1.0), p1, p2, ps, pr, reg)


def valve_initial(p: np.ndarray, q: int) -> np.ndarray:
    """Initial state of the valve with parameter block ``q``: at rest, centred, end chambers
    at their starting pressure."""
    x = np.zeros(N_VALVE)
    x[P31] = x[P32] = p[q + P.P3_0]
    x[P41] = x[P42] = p[q + P.P4_0]
    return x
