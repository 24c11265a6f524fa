"""The compiled runner: digital controller at the sheet's rate, plant integrated between samples.

Numerics. The in-plane model is stiff: the pilot's Pade delay has poles at |s| = sqrt(12)/D
(35e3 rad/s for D = 0.1 ms), the 3rd-stage spool on its end-chamber oil springs rings near
2 kHz, and an orifice feeding a small trapped volume has a real eigenvalue up to
kv*B/(V*sqrt(dp_reg)) (about 2.5e4 1/s for the actuator at full opening). An implicit
method would need a 34x34 Jacobian solve per step; instead the outer loop is digital with a
zero-order hold (the sheet: controller at 8192 Hz), so the drive is constant over each
controller interval, and the plant is integrated over that interval with classical RK4 on
``substeps`` equal sub-steps. RK4's stability boundary (|h*lambda| < 2.78 on the negative
real axis, 2.83 on the imaginary) then needs h below about 80 us, so one step per
controller sample (122 us) is unstable (the Pade poles) and the default is 2 sub-steps
(61 us). Measured against a solve_ivp Radau reference at rtol 1e-9 over 0.6 s of contact
and ramp up (tests/sim/test_reference.py), the worst channel's RMS error is 2.3e-5 of its
standard deviation with 2 sub-steps (5e-6 with 4): 200 times inside the 0.5 % target. Every parameter is a run-time array
entry, so calibration never recompiles.

Blow-up (NaN, inf, pressures below absolute zero or above three times supply) stops the
run and is reported with its time; the batch goes on with the next weld.
"""

from __future__ import annotations

from functools import cache

import numba as nb
import numpy as np

from lfwbatch.sim import params as P
from lfwbatch.sim.controller import HISTORY, X_MAX, control, controller_initial, track
from lfwbatch.sim.model import N_OUTPUTS, Composition

STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_PRESSURE_LOW = 2
STATUS_PRESSURE_HIGH = 3
STATUS_TEXT = {
    STATUS_OK: "ok",
    STATUS_NONFINITE: "state became NaN or infinite",
    STATUS_PRESSURE_LOW: "a pressure fell below absolute zero",
    STATUS_PRESSURE_HIGH: "a pressure rose above three times the supply pressure",
}


@cache
def runner(comp: Composition):
    """Compile (once per composition) and return the run function for ``comp``.

    ``run(p, ep, x0, cmd, fz, mode, ps, aux, out_k, out_w, substeps)`` simulates
    ``len(cmd)`` controller samples; inputs are per controller sample (position command [m],
    forge force [N], control mode 0/1, supply pressure [Pa], and ``aux``, a 2-D array of
    per-sample disturbance inputs whose columns the composition defines — none for the
    thesis model; the synthetic plant's sensor and wiring faults); output row i blends samples
    out_k[i] and out_k[i]+1 with weight out_w[i]. Returns (outputs, status, fail_time_s).
    """
    rhs = comp.rhs
    feedback = comp.feedback
    measure = comp.measure
    pressure_states = comp.pressure_states

    @nb.njit(cache=False)
    def rk4(x, u, fz, x_max, ps, p, ep, aux, h, k1, k2, k3, k4, tmp):
        n = x.shape[0]
        rhs(x, u, fz, x_max, ps, p, ep, aux, k1)
        for i in range(n):
            tmp[i] = x[i] + 0.5 * h * k1[i]
        rhs(tmp, u, fz, x_max, ps, p, ep, aux, k2)
        for i in range(n):
            tmp[i] = x[i] + 0.5 * h * k2[i]
        rhs(tmp, u, fz, x_max, ps, p, ep, aux, k3)
        for i in range(n):
            tmp[i] = x[i] + h * k3[i]
        rhs(tmp, u, fz, x_max, ps, p, ep, aux, k4)
        for i in range(n):
            x[i] += h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])

    @nb.njit(cache=False)
    def run(p, ep, x0, cmd, fz, mode, ps, aux, out_k, out_w, substeps):
        n = cmd.shape[0]
        n_states = x0.shape[0]
        x = x0.copy()
        k1 = np.empty(n_states)
        k2 = np.empty(n_states)
        k3 = np.empty(n_states)
        k4 = np.empty(n_states)
        tmp = np.empty(n_states)
        scratch = np.empty(n_states)
        row = np.empty(N_OUTPUTS)
        out = np.full((out_k.shape[0], N_OUTPUTS), np.nan)
        fs = p[P.CTRL_RATE_HZ]
        h = 1.0 / fs / substeps
        cs = controller_initial(p)
        cmd_hist = np.zeros(HISTORY)
        pos_hist = np.zeros(HISTORY)
        next_out = 0
        p_low = -p[P.ATM_PA]
        p_high = 3.0 * p[P.SUPPLY_PA]
        for k in range(n):
            pos, force = feedback(x, fz[k], cs[X_MAX], p, ep, aux[k])
            u = control(k, cs, cmd_hist, pos_hist, cmd[k], mode[k], pos, force, p)
            while next_out < out_k.shape[0] and out_k[next_out] <= k:
                measure(x, u, fz[k], cs[X_MAX], ps[k], p, ep, aux[k], scratch, row)
                if out_k[next_out] == k:
                    for j in range(N_OUTPUTS):
                        out[next_out, j] = row[j] * (1.0 - out_w[next_out])
                    if out_w[next_out] == 0.0:
                        next_out += 1
                    else:
                        break
                else:  # second end of a blended output
                    for j in range(N_OUTPUTS):
                        out[next_out, j] += row[j] * out_w[next_out]
                    next_out += 1
            if k == n - 1:
                break
            for _ in range(substeps):
                rk4(x, u, fz[k], cs[X_MAX], ps[k], p, ep, aux[k], h, k1, k2, k3, k4, tmp)
            track(cs, feedback(x, fz[k], cs[X_MAX], p, ep, aux[k])[0], p)
            for i in range(n_states):
                if not np.isfinite(x[i]):
                    return out, STATUS_NONFINITE, (k + 1) / fs
            for i in pressure_states:
                if x[i] < p_low:
                    return out, STATUS_PRESSURE_LOW, (k + 1) / fs
                if x[i] > p_high:
                    return out, STATUS_PRESSURE_HIGH, (k + 1) / fs
        return out, STATUS_OK, np.nan

    return run
