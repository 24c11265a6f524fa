"""The runner's fast paths: the exact pilot block, the loop's recompiled functions, the
reuse of ``measure``'s rates, and the checks that guard them."""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np
import pytest
from scipy.linalg import expm

from lfwbatch.sim import model as M
from lfwbatch.sim import params as P
from lfwbatch.sim.integrate import (
    R1,
    R2,
    R3,
    G,
    check_composition,
    loop_compiled,
    pilot_propagators,
)
from lfwbatch.sim.model import N_OUTPUTS, OUTPUTS, THESIS_MODEL, Composition
from lfwbatch.sim.model import measure as thesis_measure
from lfwbatch.sim.model import rhs as thesis_rhs
from lfwbatch.sim.run import run_inputs, setpoint_inputs
from lfwbatch.sim.valve import PADE2, pilot, pilot_matrix

from .conftest import short_recipe

EP = np.zeros(0)


def test_pilot_matrix_is_the_pilot(blisk_a):
    a, b = pilot_matrix(blisk_a)
    rng = np.random.default_rng(1)
    for _ in range(20):
        z = rng.normal(size=4) * np.array([1e-9, 1e-4, 0.5, 1e3])
        drive = rng.uniform(-1, 1)
        rates = np.array(pilot(*z, drive, blisk_a, P.VALVE_A_PARAMS))
        np.testing.assert_allclose(rates, a @ z + b * drive, rtol=1e-12, atol=1e-9)
    assert b[PADE2] == 1.0


def test_propagators_are_the_exact_pilot_update(blisk_a):
    h = 1.0 / blisk_a[P.CTRL_RATE_HZ]
    ops, vecs = pilot_propagators(blisk_a, h)
    a, b = pilot_matrix(blisk_a)
    e, e2 = expm(h * a), expm(0.5 * h * a)
    np.testing.assert_allclose(ops[0], e2, rtol=1e-10, atol=1e-12 * np.abs(e2).max())
    np.testing.assert_allclose(ops[1], e, rtol=1e-10, atol=1e-12 * np.abs(e).max())
    # constant drive: the update is e^{hA} z + A^-1 (e^{hA} - I) b d, the exact solution
    g_exact = np.linalg.solve(a, (e2 - np.eye(4)) @ b)
    step_exact = np.linalg.solve(a, (e - np.eye(4)) @ b)
    np.testing.assert_allclose(vecs[G], g_exact, rtol=1e-8, atol=1e-12 * np.abs(g_exact).max())
    constant = vecs[R1] + 2.0 * vecs[R2] + vecs[R3]  # d1 = d2 = d3 = d4
    np.testing.assert_allclose(
        constant, step_exact, rtol=1e-8, atol=1e-12 * np.abs(step_exact).max()
    )


def test_loop_copies_compute_the_same_rates(blisk_a):
    x0 = THESIS_MODEL.initial_state(blisk_a, EP)
    rng = np.random.default_rng(2)
    fast_rhs, fast_measure = loop_compiled(thesis_rhs), loop_compiled(thesis_measure)
    assert loop_compiled(thesis_rhs) is fast_rhs
    for _ in range(10):
        x = x0 + rng.normal(size=x0.size) * np.where(x0 != 0, 1e5, 1e-4)
        args = (x, rng.uniform(-1, 1), 1e5, 1e-3, blisk_a[P.SUPPLY_PA], blisk_a, EP, EP)
        d1, d2 = np.empty_like(x), np.empty_like(x)
        r1, r2 = np.empty(N_OUTPUTS), np.empty(N_OUTPUTS)
        thesis_measure(*args, d1, r1)
        fast_measure(*args, d2, r2)
        np.testing.assert_allclose(d2, d1, rtol=1e-11, atol=1e-11 * np.abs(d1).max())
        np.testing.assert_allclose(r2, r1, rtol=1e-11, atol=1e-11 * np.abs(r1).max())
        d2[:] = np.nan
        fast_rhs(*args, d2)  # writes every state's rate
        np.testing.assert_allclose(d2, d1, rtol=1e-11, atol=1e-11 * np.abs(d1).max())


@dataclass(frozen=True, eq=False)
class Shifted(Composition):
    """The thesis model told that its valves sit one state later than they do."""

    valve_offsets: tuple[int, ...] = (1, 13)


def test_a_composition_whose_pilots_are_elsewhere_is_refused(blisk_a):
    comp = Shifted(**{f: getattr(THESIS_MODEL, f) for f in THESIS_MODEL.__dataclass_fields__})
    x0 = comp.initial_state(blisk_a, EP)
    with pytest.raises(ValueError, match="valve offset 1"):
        check_composition(comp, blisk_a, EP, x0, EP)
    assert check_composition(THESIS_MODEL, blisk_a, EP, x0, EP)  # measure leaves dx/dt


@nb.njit(cache=False)
def measure_without_rates(x, u, fz, x_max, ps, p, ep, aux, dx, out):
    """The thesis model's measure, leaving no rates behind (the runner cannot reuse them)."""
    thesis_measure(x, u, fz, x_max, ps, p, ep, aux, dx, out)
    for i in range(dx.shape[0]):
        dx[i] = 0.0


def test_reusing_measure_rates_changes_only_rounding(machine, blisk_a, record_time):
    comp = Composition(
        "no-reuse", THESIS_MODEL.n_states, THESIS_MODEL.rhs, THESIS_MODEL.feedback,
        measure_without_rates, THESIS_MODEL.initial_state, THESIS_MODEL.pressure_states,
    )  # fmt: skip
    x0 = comp.initial_state(blisk_a, EP)
    assert not check_composition(comp, blisk_a, EP, x0, EP)
    t = record_time(0.15)
    inputs = setpoint_inputs(short_recipe(machine), machine, t)
    a = run_inputs(THESIS_MODEL, blisk_a, EP, inputs, t)
    b = run_inputs(comp, blisk_a, EP, inputs, t)
    assert a.ok and b.ok
    for name in OUTPUTS:  # the same equations; rounding differs (measure's inlined copy)
        diff = np.max(np.abs(a.channels[name] - b.channels[name]))
        assert diff <= 1e-9 * np.std(b.channels[name]), name


def test_nan_is_still_detected_under_fast_math(machine, blisk_a, record_time):
    t = record_time(0.1)
    inputs = setpoint_inputs(short_recipe(machine), machine, t)
    p = blisk_a.copy()
    p[P.ACT_LEAK] = np.nan  # the actuator chambers leak NaN from the first step
    res = run_inputs(THESIS_MODEL, p, EP, inputs, t)
    assert not res.ok
    assert res.reason.startswith("state became NaN or infinite")
    assert res.fail_time_s == pytest.approx(1.0 / p[P.CTRL_RATE_HZ], rel=1e-12)


def test_exact_pilot_has_no_step_limit_and_substeps_converge(machine, blisk_a, record_time):
    """A 100x faster pilot delay would need 100x smaller explicit steps; here it runs at
    one step per sample, and 1 and 2 steps per sample agree (RMS within 1e-3 of the std)."""
    t = record_time(0.3)
    inputs = setpoint_inputs(short_recipe(machine), machine, t)
    p = blisk_a.copy()
    p[list(P.indices("pilot_delay_s"))] = 1e-6
    one = run_inputs(THESIS_MODEL, p, EP, inputs, t, substeps=1)
    two = run_inputs(THESIS_MODEL, p, EP, inputs, t, substeps=2)
    assert one.ok and two.ok
    for name in OUTPUTS:
        err = np.sqrt(np.mean((one.channels[name] - two.channels[name]) ** 2))
        assert err <= 1e-3 * np.std(two.channels[name]), name


@nb.njit(cache=False)
def rhs(x, u, fz, x_max, ps, p, ep, aux, dx):
    """A wrapper named like what it wraps: the thesis rhs, called as a module attribute."""
    return M.rhs(x, u, fz, x_max, ps, p, ep, aux, dx)


@nb.njit(cache=False)
def countdown(n):
    return 0 if n <= 0 else countdown(n - 1)


def test_loop_copies_follow_module_attributes_and_refuse_recursion(blisk_a):
    fast = loop_compiled(rhs)  # the name 'rhs' in M.rhs is not this module's rhs
    x0 = THESIS_MODEL.initial_state(blisk_a, EP)
    args = (x0, 0.3, 1e5, 1e-3, blisk_a[P.SUPPLY_PA], blisk_a, EP, EP)
    d1, d2 = np.empty_like(x0), np.empty_like(x0)
    thesis_rhs(*args, d1)
    fast(*args, d2)
    np.testing.assert_allclose(d2, d1, rtol=1e-11, atol=1e-11 * np.abs(d1).max())
    with pytest.raises(ValueError, match="calls itself"):
        loop_compiled(countdown)
