"""Physics checks of the model against the thesis's data and conservation laws, as functions.

A solver comparison cannot catch a wrong equation; these can: the three-stage valve's
frequency response and the 3rd stage's slew time (Table 4), the resonator's tuning
(4.2.5.2), the acceleration the integrator produced against the force balance of eq (32),
and the actuator's energy balance (hydraulic power in = work on the load + losses + stored).
Each compares the model with data or with a law it must obey, not an expression with
itself: tests/sim/test_physics.py also runs them on copies of the model with a flipped sign
and sees them fail.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from lfwbatch.sim import params as P
from lfwbatch.sim.hydraulics import four_way_flows
from lfwbatch.sim.resonator import N_RESONATOR, resonator_initial, resonator_rates
from lfwbatch.sim.valve import N_VALVE, X3, X4, spool_stage, valve_initial, valve_rates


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


@nb.njit(cache=True)
def _slew_run(p, q, h, n):
    """RK4 run of valve block ``q``'s 3rd-stage spool with its pilot held fully open (the
    pilot's metering at +1), from rest at centre; returns the spool position per step [m]."""
    x = np.zeros(4)  # x3, v3, pc1, pc2
    x[2] = x[3] = p[q + P.P3_0]
    out = np.empty(n)
    k = np.empty((4, 4))
    tmp = np.empty(4)
    ps, pr, reg = p[P.SUPPLY_PA], p[P.RETURN_PA], p[P.DP_REG_PA]
    for i in range(n):
        out[i] = x[0]
        for stage in range(4):
            for j in range(4):
                w = 0.0 if stage == 0 else (1.0 if stage == 3 else 0.5)
                tmp[j] = x[j] + w * h * (k[stage - 1, j] if stage > 0 else 0.0)
            qs1, qs2 = four_way_flows(p[q + P.KV_PILOT], 1.0, tmp[2], tmp[3], ps, pr, reg)
            k[stage, 0], k[stage, 1], k[stage, 2], k[stage, 3] = spool_stage(
                qs1, qs2, tmp[0], tmp[1], tmp[2], tmp[3], p[q + P.A3_M2], p[q + P.M3_KG],
                p[q + P.V3_M3], p[q + P.LEAK3], p[q + P.B3], 1.0, p[q + P.STOP3_K],
                p[q + P.STOP3_C], p[P.BULK_MODULUS_PA], p[P.CAV_ABS_PA], p[P.ATM_PA],
            )  # fmt: skip
        for j in range(4):
            x[j] += h / 6.0 * (k[0, j] + 2.0 * (k[1, j] + k[2, j]) + k[3, j])
    return out


def third_stage_slew_time(p: np.ndarray, q: int = P.VALVE_A_PARAMS) -> float:
    """Time [s] the model's 3rd-stage spool takes from centre to its half stroke with the
    pilot fully open (Table 4's 'slew time, 0 to 100 %'), from the valve equations (pilot
    metering, end-chamber compressibility, spool mass); end stops moved out of the way."""
    h = 1e-6
    x = _slew_run(p, q, h, 40_000)
    s3 = p[q + P.S3_M]
    reached = np.nonzero(x >= s3)[0]
    if not len(reached):
        return math.inf
    i = int(reached[0])
    return float((i - 1 + (s3 - x[i - 1]) / (x[i] - x[i - 1])) * h)


@nb.njit(cache=True)
def _resonator_mech_rhs(z, p, dz):
    """Cage mass on the resonator alone (y, vy, the resonator's states); no actuator, no weld."""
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
    scale = np.array([1e-6, 1e-4] + [1.0, 1.0, 1e-6, 1e-4, 1e-6, 1e-4, 1.0, 1.0])
    for j in range(n):
        z = z0.copy()
        z[j] += scale[j]
        f1 = np.empty(n)
        _resonator_mech_rhs(z, p, f1)
        jac[:, j] = (f1 - f0) / scale[j]
    freqs = np.abs(np.linalg.eigvals(jac).imag) / (2 * np.pi)
    return float(np.min(freqs[freqs > 1.0]))


def _derivative(v: np.ndarray, dt: float) -> np.ndarray:
    """Central differences (one-sided at the ends) of samples ``v`` spaced ``dt`` [s]."""
    return np.gradient(v, dt)


def seal_friction(v: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The actuator seals' Coulomb friction [N] at piston velocity ``v`` [m/s] (Table 5:
    ``actuator.coulomb_friction``, 0), opposing the motion with a 1 mm/s tanh."""
    return p[P.ACT_COULOMB_N] * np.tanh(v / 1e-3)


def acceleration_residual(channels: dict[str, np.ndarray], p: np.ndarray, dt: float) -> np.ndarray:
    """The model's acceleration differentiated twice from its own position output minus
    eq (32) from its pressures and load: a - ((P1-P2)*A - F_seal - F)/M [m/s^2], on
    outputs spaced ``dt`` [s] (inside the working stroke: the end cushions are not in it).
    The position is what the integrator made of the rates; the right-hand side is the
    actuator's force balance; a wrong sign or mass in the mechanics leaves a residual of the
    size of the term it touches."""
    y = channels["position_m"]
    v = _derivative(y, dt)
    a = _derivative(v, dt)
    force = (channels["actuator_p1_pa"] - channels["actuator_p2_pa"]) * p[P.ACT_AREA_M2]
    eq32 = (force - seal_friction(v, p) - channels["force_n"]) / p[P.MOVING_MASS_KG]
    return a - eq32


def energy_balance(channels: dict[str, np.ndarray], p: np.ndarray, dt: float) -> dict[str, float]:
    """Energy over a run [J] from the model's outputs spaced ``dt`` [s], actuator side:
    hydraulic energy in through the valves (integral of P1*Q1 - P2*Q2, Q1 into C1 and Q2 out
    of C2, both valves) against work on the load (integral of F*v), seal friction, leakage
    and bleed losses ((P1-P2) times the cross flow), oil compression stored in the chambers
    (integral of P*V/B*dP/dt, V following the piston) and the moving mass's kinetic energy.
    ``imbalance`` is the remainder as a share of the hydraulic energy exchanged (integral
    of |P1*Q1 - P2*Q2|): zero for equations that conserve energy (eqs 32-36)."""
    y = channels["position_m"]
    v = _derivative(y, dt)
    p1, p2 = channels["actuator_p1_pa"], channels["actuator_p2_pa"]
    q1 = channels["valve_a_q1_m3_s"] + channels["valve_b_q1_m3_s"]
    q2 = channels["valve_a_q2_m3_s"] + channels["valve_b_q2_m3_s"]
    area, v0, bulk = p[P.ACT_AREA_M2], p[P.ACT_V0_M3], p[P.BULK_MODULUS_PA]
    cross = p[P.ACT_LEAK] * (p1 - p2)
    if p[P.ACT_BLEED] != 0.0:
        dp, reg = p1 - p2, p[P.DP_REG_PA]
        cross = cross + p[P.ACT_BLEED] * dp / np.sqrt(np.sqrt(dp * dp + reg * reg))
    power = {
        "hydraulic_in": p1 * q1 - p2 * q2,
        "load": channels["force_n"] * v,
        "seal_friction": seal_friction(v, p) * v,
        "leakage": (p1 - p2) * cross,
        "compression": (
            p1 * (v0 + area * y) * _derivative(p1, dt) + p2 * (v0 - area * y) * _derivative(p2, dt)
        )
        / bulk,
    }
    energy = {k: float(np.trapezoid(w, dx=dt)) for k, w in power.items()}
    energy["kinetic"] = 0.5 * p[P.MOVING_MASS_KG] * float(v[-1] ** 2 - v[0] ** 2)
    out_terms = ("load", "seal_friction", "leakage", "compression", "kinetic")
    remainder = energy["hydraulic_in"] - sum(energy[k] for k in out_terms)
    exchanged = float(np.trapezoid(np.abs(power["hydraulic_in"]), dx=dt))
    energy["imbalance"] = remainder / exchanged
    return energy
