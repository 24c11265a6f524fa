"""Physics checks of the model against the thesis's data (Table 4, 4.2.5.2), as functions.

A solver comparison cannot catch a wrong equation; these can: the three-stage valve's
frequency response, the rated flows, the resonator's tuning and the actuator force balance.
Used by the tests and by ``docs/model.md``.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from lfwbatch.sim import params as P
from lfwbatch.sim.hydraulics import four_way_flows
from lfwbatch.sim.resonator import N_RESONATOR, resonator_initial, resonator_rates
from lfwbatch.sim.valve import N_VALVE, X3, X4, valve_initial, valve_rates


@nb.njit(cache=True)
def _valve_demand_rates(x, t, freq_hz, amp, p, dx):
    """One valve's rates with the servo drive chosen so the analog 4th-stage loop asks the
    3rd stage for ``amp*sin(2 pi f t)``: demand = kp4*(u*S4 - X4) => u = (demand/kp4 + X4)/S4.
    The actuator ports sit at mid pressure."""
    q = P.VALVE_A_PARAMS
    d = amp * np.sin(2.0 * np.pi * freq_hz * t)
    u = (d / p[P.KP4_1_M] + p[q + P.LVDT4] * x[X4]) / p[q + P.S4_M]
    pm = 0.5 * (p[P.SUPPLY_PA] + p[P.RETURN_PA])
    valve_rates(x, 0, q, u, pm, pm, p[P.SUPPLY_PA], p, dx)


@nb.njit(cache=True)
def _three_stage_run(p, x0, freq_hz, amp, cycles, h):
    """RK4 run of one valve under a sinusoidal 3rd-stage demand; returns (t, x3/s3)."""
    n = int(cycles / freq_hz / h)
    x = x0.copy()
    k1 = np.empty(N_VALVE)
    k2 = np.empty(N_VALVE)
    k3 = np.empty(N_VALVE)
    k4 = np.empty(N_VALVE)
    tmp = np.empty(N_VALVE)
    t = np.arange(n) * h
    resp = np.empty(n)
    for i in range(n):
        resp[i] = x[X3] / p[P.VALVE_A_PARAMS + P.S3_M]
        _valve_demand_rates(x, t[i], freq_hz, amp, p, k1)
        for j in range(N_VALVE):
            tmp[j] = x[j] + 0.5 * h * k1[j]
        _valve_demand_rates(tmp, t[i] + 0.5 * h, freq_hz, amp, p, k2)
        for j in range(N_VALVE):
            tmp[j] = x[j] + 0.5 * h * k2[j]
        _valve_demand_rates(tmp, t[i] + 0.5 * h, freq_hz, amp, p, k3)
        for j in range(N_VALVE):
            tmp[j] = x[j] + h * k3[j]
        _valve_demand_rates(tmp, t[i] + h, freq_hz, amp, p, k4)
        for j in range(N_VALVE):
            x[j] += h / 6.0 * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j])
    return t, resp


def three_stage_response(
    p: np.ndarray, freq_hz: float, amplitude: float = 0.05
) -> tuple[float, float]:
    """Amplitude ratio [dB] and phase [deg] of the 3rd-stage spool (normalised) to its
    normalised demand at ``freq_hz``, small signal, 4th stage held at mid pressure."""
    cycles = max(20.0, freq_hz * 0.2)
    t, r = _three_stage_run(p, valve_initial(p, P.VALVE_A_PARAMS), freq_hz, amplitude, cycles, 5e-6)
    sel = t >= t[-1] / 2  # drop the start-up transient
    basis = np.column_stack(
        [
            np.sin(2 * np.pi * freq_hz * t[sel]),
            np.cos(2 * np.pi * freq_hz * t[sel]),
            np.ones(sel.sum()),
        ]
    )
    a, b, _ = np.linalg.lstsq(basis, r[sel], rcond=None)[0]
    gain = math.hypot(a, b) / amplitude
    return 20 * math.log10(gain), math.degrees(math.atan2(b, a))


def rated_flow(kv: float, p: np.ndarray, land_drop_pa: float) -> float:
    """Flow [m^3/s] of one metering land, fully open, at pressure drop ``land_drop_pa``."""
    ps = p[P.SUPPLY_PA]
    q1, _ = four_way_flows(kv, 1.0, ps - land_drop_pa, 0.0, ps, p[P.RETURN_PA], p[P.DP_REG_PA])
    return q1


@nb.njit(cache=True)
def _resonator_mech_rhs(z, p, dz):
    """Cage mass on the resonator alone (y, vy, 6 resonator states); no actuator, no weld."""
    dz[0] = z[1]
    f_res = resonator_rates(z, 2, z[0], z[1], p, dz)
    dz[1] = -f_res / p[P.MOVING_MASS_KG]


def resonator_frequency(p: np.ndarray) -> float:
    """Lowest natural frequency [Hz] of the moving mass on the resonator (linearised)."""
    n = 2 + N_RESONATOR
    z0 = np.zeros(n)
    z0[2:] = resonator_initial(p)
    f0 = np.empty(n)
    _resonator_mech_rhs(z0, p, f0)
    jac = np.empty((n, n))
    scale = np.array([1e-6, 1e-4] + [1.0, 1.0, 1e-6, 1e-4, 1e-6, 1e-4])
    for j in range(n):
        z = z0.copy()
        z[j] += scale[j]
        f1 = np.empty(n)
        _resonator_mech_rhs(z, p, f1)
        jac[:, j] = (f1 - f0) / scale[j]
    freqs = np.abs(np.linalg.eigvals(jac).imag) / (2 * np.pi)
    return float(np.min(freqs[freqs > 1.0]))


def force_balance_residual(channels: dict[str, np.ndarray], p: np.ndarray) -> np.ndarray:
    """(P1-P2)*A - F - M*a [N] from output channels, eq (32): zero within the working stroke."""
    return (
        (channels["actuator_p1_pa"] - channels["actuator_p2_pa"]) * p[P.ACT_AREA_M2]
        - channels["force_n"]
        - p[P.MOVING_MASS_KG] * channels["acceleration_m_s2"]
    )
