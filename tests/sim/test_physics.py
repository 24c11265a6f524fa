"""Physics checks: the model reproduces the thesis's data (Table 4, 4.2.5.2) and obeys the
force balance of eq 32 and the conservation of energy; the checks fail on a flipped sign."""

from __future__ import annotations

import dataclasses

import numba as nb
import numpy as np
import pytest

from lfwbatch.sim import model as M
from lfwbatch.sim import params as P
from lfwbatch.sim.actuator import actuator_pressure_rates
from lfwbatch.sim.checks import (
    acceleration_residual,
    energy_balance,
    resonator_frequency,
    third_stage_slew_time,
    three_stage_response,
)
from lfwbatch.sim.hydraulics import end_stop_force
from lfwbatch.sim.inputs import SetPoints
from lfwbatch.sim.integrate import rebound
from lfwbatch.sim.model import THESIS_MODEL
from lfwbatch.sim.resonator import PG1, PG2
from lfwbatch.sim.run import run_inputs, setpoint_inputs

from .conftest import short_recipe


def test_three_stage_valve_lags_90_degrees_near_150_hz_at_minus_8_db(blisk_a):
    gain_db, phase_deg = three_stage_response(blisk_a, 150.0)
    assert phase_deg == pytest.approx(-90.0, abs=5.0)  # Table 4: 90 deg lag at 150 Hz
    assert gain_db == pytest.approx(-8.0, abs=1.0)  # Table 4: -8 dB there


def test_three_stage_valve_passes_low_frequencies(blisk_a):
    gain_db, phase_deg = three_stage_response(blisk_a, 10.0)
    assert abs(gain_db) < 0.5 and -20.0 < phase_deg < 0.0


def test_third_stage_slews_its_half_stroke_in_table_4s_time(machine, blisk_a):
    # Table 4: 5.33 ms from 0 to 100 % of the half stroke at full pilot opening
    assert third_stage_slew_time(blisk_a) == pytest.approx(5.33e-3, rel=0.03)
    assert machine.third_stage.slew_time_full_step == 5.33e-3


def test_every_component_resonator_is_tuned_near_its_weld_frequency(machine):
    for comp in machine.components.values():
        p = P.pack(machine, comp, comp.amplitude_m, comp.frequency_hz, comp.forge_force_n)
        f = resonator_frequency(p)
        assert f == pytest.approx(comp.frequency_hz, rel=0.10), comp.name


def test_nitrogen_pressures_keep_the_polytropic_law_of_eq_42(blisk_a):
    """The gas pressures are states integrated from eq (42)'s time derivative; integrated
    tightly, (P_gas + Patm) * (V3 + A2 x)^n must stay at its pre-charge value while the cage
    swings on the resonator (the pistons move by millimetres)."""
    from scipy.integrate import solve_ivp

    from lfwbatch.sim.checks import _resonator_mech_rhs
    from lfwbatch.sim.resonator import XN1, XN2, resonator_initial

    p = blisk_a
    z0 = np.concatenate([[0.0, 0.5], resonator_initial(p)])  # the cage launched at 0.5 m/s

    def f(_t, z):
        dz = np.empty_like(z)
        _resonator_mech_rhs(z, p, dz)
        return dz

    t = np.linspace(0.0, 0.2, 2001)
    sol = solve_ivp(f, (0.0, 0.2), z0, method="DOP853", t_eval=t, rtol=1e-12, atol=1e-15)
    assert sol.success
    atm, v3, a2, n = p[P.ATM_PA], p[P.RES_V3_M3], p[P.RES_A2_M2], p[P.RES_N]
    law = (p[P.RES_P0_PA] + atm) * v3**n
    for pg, xn in ((PG1, XN1), (PG2, XN2)):
        x = sol.y[2 + xn]
        assert np.ptp(x) > 1e-3, "the nitrogen pistons hardly moved: the check says nothing"
        invariant = (sol.y[2 + pg] + atm) * (v3 + a2 * x) ** n
        assert np.max(np.abs(invariant / law - 1.0)) < 1e-9


@nb.njit
def measure_gas(x, u, fz, x_max, ps, p, ep, aux, dx, out):
    """The thesis model's outputs with the nitrogen volumes' pressure states in place of
    the resonator's oil pressures (so the runner's gas states can be read)."""
    M.measure(x, u, fz, x_max, ps, p, ep, aux, dx, out)
    out[M.O_RP1] = x[M.RES + PG1]
    out[M.O_RP2] = x[M.RES + PG2]


def test_the_runner_keeps_eq_42_over_a_whole_weld(machine, blisk_a, record_time):
    """The compiled runner integrates the gas pressures with everything else at one step
    per controller sample; over a whole 6 s weld they must stay on eq (42) of the nitrogen
    pistons' positions (its local error drifts them by about 7e-8 of the pressure per s)."""
    gas = dataclasses.replace(THESIS_MODEL, name="gas-states", measure=measure_gas)
    c = machine.component("blisk-a")
    sp = SetPoints(
        c.frequency_hz, c.amplitude_m, c.contact_s, c.ramp_up_s, c.conditioning_s + c.burnoff_s,
        c.ramp_down_s, c.forging_s, c.seating_force_n, c.friction_force_n, c.forge_force_n,
        machine.forge.response_time_constant,
    )  # fmt: skip
    t = record_time(sp.duration_s)
    res = run_inputs(gas, blisk_a, np.zeros(0), setpoint_inputs(sp, machine, t), t)
    assert res.ok and sp.duration_s > 5.5
    atm, v3, a2, n = blisk_a[P.ATM_PA], blisk_a[P.RES_V3_M3], blisk_a[P.RES_A2_M2], blisk_a[P.RES_N]
    for pg, xn in (("resonator_p1_pa", "resonator_x1_m"), ("resonator_p2_pa", "resonator_x2_m")):
        x = res.channels[xn]
        assert np.ptp(x) > 1e-3
        law = (blisk_a[P.RES_P0_PA] + atm) * (v3 / (v3 + a2 * x)) ** n
        assert np.max(np.abs((res.channels[pg] + atm) / law - 1.0)) < 1e-6


DENSE_HZ = 8192.0  # one output per controller sample


@pytest.fixture(scope="module")
def dense_run(machine):
    """A short weld with outputs at every controller sample, and its inputs."""
    sp = short_recipe(machine, hold_s=0.3)
    t = np.arange(int(sp.duration_s * DENSE_HZ)) / DENSE_HZ
    return t, setpoint_inputs(sp, machine, t)


def with_seal_friction(p: np.ndarray, flip: float = 0.0) -> np.ndarray:
    """``p`` with 4.5 kN of actuator seal friction (Table 5 has none), and the flip flag
    :class:`Flipped` reads (0: no flip)."""
    out = np.append(p, flip)
    out[P.ACT_COULOMB_N] = 4.5e3
    return out


def accel_error(res, p) -> float:
    """RMS of :func:`acceleration_residual` as a share of the acceleration's std."""
    r = acceleration_residual(res.channels, p, 1.0 / DENSE_HZ)[2:-2]
    return float(np.sqrt(np.mean(r**2)) / np.std(res.channels["acceleration_m_s2"]))


def test_integrated_acceleration_obeys_the_force_balance_of_eq_32(blisk_a, dense_run):
    t, inputs = dense_run
    p = with_seal_friction(blisk_a)
    res = run_inputs(THESIS_MODEL, p, np.zeros(0), inputs, t)
    assert res.ok
    assert accel_error(res, p) < 0.02  # finite differences of the position: 0.8 %


def test_energy_balances_over_a_weld(blisk_a, dense_run):
    t, inputs = dense_run
    p = with_seal_friction(blisk_a)
    res = run_inputs(THESIS_MODEL, p, np.zeros(0), inputs, t)
    e = energy_balance(res.channels, p, 1.0 / DENSE_HZ)
    assert e["load"] > 0.5 * e["hydraulic_in"] and e["seal_friction"] > 0.0
    assert abs(e["imbalance"]) < 2e-3  # trapezoid and differences: 1.6e-4


FLIP = P.N_PARAMS  # the flag's entry: 1 flips the seal friction, 2 the C2 port flow


@nb.njit(inline="always")
def flipped_force(y, vy, p1, p2, p):
    """actuator_force with the seal friction's sign flipped when the flag is 1."""
    cushion = end_stop_force(y, vy, p[P.ACT_HALF_STROKE_M], p[P.BUFFER_K], p[P.BUFFER_C])
    sign = 1.0 if p[FLIP] == 1.0 else -1.0
    return (p1 - p2) * p[P.ACT_AREA_M2] + cushion + sign * p[P.ACT_COULOMB_N] * np.tanh(vy / 1e-3)


@nb.njit(inline="always")
def flipped_rates(y, vy, p1, p2, q1, q2, p):
    """actuator_pressure_rates with the valves' C2 flow entering C2 when the flag is 2."""
    return actuator_pressure_rates(y, vy, p1, p2, q1, -q2 if p[FLIP] == 2.0 else q2, p)


@pytest.fixture(scope="module")
def flipped():
    """The thesis model with the two flippable subsystems (one compilation for both)."""
    globs = {**vars(M), "actuator_force": flipped_force, "actuator_pressure_rates": flipped_rates}
    rhs = nb.njit(rebound(M.rhs.py_func, globs, "__flipped"))
    measure = nb.njit(rebound(M.measure.py_func, {**globs, "rhs": rhs}, "__flipped"))
    return dataclasses.replace(THESIS_MODEL, name="flipped", rhs=rhs, measure=measure)


def test_the_checks_fail_on_a_model_with_a_flipped_sign(blisk_a, dense_run, flipped):
    t, inputs = dense_run
    p = with_seal_friction(blisk_a)
    same = run_inputs(flipped, p, np.zeros(0), inputs, t)  # flag 0: the thesis model
    assert accel_error(same, p) < 0.02
    seal = run_inputs(flipped, with_seal_friction(blisk_a, 1.0), np.zeros(0), inputs, t)
    assert seal.ok and accel_error(seal, p) > 0.05
    port = run_inputs(flipped, with_seal_friction(blisk_a, 2.0), np.zeros(0), inputs, t)
    # the C2 port filling instead of draining drives the pressures up until the run stops;
    # the energy balance fails over what ran before that
    ran = t < (port.fail_time_s if not port.ok else np.inf) - 0.005
    assert ran.sum() > 0.05 * DENSE_HZ
    before = {k: v[ran] for k, v in port.channels.items()}
    assert abs(energy_balance(before, p, 1.0 / DENSE_HZ)["imbalance"]) > 0.05
    assert (
        abs(
            energy_balance({k: v[ran] for k, v in same.channels.items()}, p, 1.0 / DENSE_HZ)[
                "imbalance"
            ]
        )
        < 2e-3
    )


def test_position_follows_command_after_apc_converges(machine, blisk_a, record_time):
    t = record_time(1.6)
    inputs = setpoint_inputs(short_recipe(machine, hold_s=1.0), machine, t)
    res = run_inputs(THESIS_MODEL, blisk_a, np.zeros(0), inputs, t)
    hold = (t > 0.9) & (t < 1.3)
    err = res.channels["position_m"][hold] - res.channels["command_position_m"][hold]
    amp = machine.component("blisk-a").amplitude_m
    assert np.sqrt(np.mean(err**2)) < 0.05 * amp / np.sqrt(2)
