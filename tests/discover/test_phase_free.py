"""Contact and forging compared by spectrum: a hunting out of step with the recording is no
mismatch, one the model lacks is; the objective keeps only their offset and trend there."""

from __future__ import annotations

import numpy as np
import pytest

from lfwbatch.calibrate.residual import plan_residuals, residual_vector
from lfwbatch.channels import PHASES
from lfwbatch.discover.locate import pooled_nrmse, weld_cells
from lfwbatch.discover.phase_free import HELD_PHASES, independent_rows, objective
from lfwbatch.io.phases import detect_phases
from lfwbatch.machine import load_machine
from tests.modelwelds import model_weld, with_added

SIGNAL = "force_n"
HUNT_HZ = 23.0  # a hunting of the load loop, well inside the low-pass


@pytest.fixture(scope="module")
def weld():
    return model_weld(0, noise=False)


def _hunt(weld, phases, amplitude, phase_rad, freq_hz=HUNT_HZ, phase="forging"):
    """A sinusoidal hunting of ``amplitude`` [N] in ``phase`` only."""
    t = weld.time_s
    inside = phases.mask(phase, t)
    return np.where(inside, amplitude * np.sin(2 * np.pi * freq_hz * t + phase_rad), 0.0)


def _forging_energy(weld, phases, model, phase="forging"):
    cells = weld_cells(weld, phases, model, load_machine()).energy
    return sum(v for (s, ph, _), v in cells.items() if s == SIGNAL and ph == phase)


def _forging_ramp(weld, phases):
    """A load change in forging only: 3 kN rising to 5 kN [N]."""
    t = weld.time_s
    forging = phases.mask("forging", t)
    t0, t1 = t[forging][0], t[forging][-1]
    return np.where(forging, 3e3 + 2e3 * (t - t0) / (t1 - t0), 0.0)


def test_the_held_phases_are_contact_and_forging():
    assert [PHASES[i] for i in HELD_PHASES] == ["contact", "forging"]


def test_a_hunting_out_of_step_is_no_mismatch_and_a_missing_one_is(weld):
    """Recording hunts at A; a model that hunts at A a third of a period late leaves (almost)
    nothing in forging, one that does not hunt leaves A^2/2 (in units of the variance, times
    the phase's share), one that hunts at A/2 leaves (A/2)^2/2. Sample by sample the late
    one would leave |e^{i 2pi/3} - 1|^2 A^2/2 = 3 A^2/2. The difference of two spectra's
    magnitudes is never larger than that of the spectra (triangle inequality), and the
    forging's own load change shares the band a little, so the lack shows slightly below
    A^2/2 (0.94 of it measured)."""
    phases = detect_phases(weld)
    base = {k: np.asarray(v) for k, v in weld.channels.items()}
    a = 0.2 * float(np.std(weld[SIGNAL]))
    rec = with_added(weld, SIGNAL, _hunt(weld, phases, a, 0.0))
    frac = phases.mask("forging", weld.time_s).mean()
    unit = (a / np.std(rec[SIGNAL])) ** 2 / 2 * frac  # A^2/2 as an energy
    late = {**base, SIGNAL: base[SIGNAL] + _hunt(weld, phases, a, 2 * np.pi / 3)}
    half = {**base, SIGNAL: base[SIGNAL] + _hunt(weld, phases, a / 2, 1.0)}
    assert _forging_energy(rec, phases, late) < 0.03 * unit
    assert 0.9 * unit < _forging_energy(rec, phases, base) <= unit
    assert _forging_energy(rec, phases, half) == pytest.approx(0.25 * unit, rel=0.1)


def test_a_hunting_at_another_frequency_is_a_mismatch_of_both(weld):
    """Recording at 20 Hz, model at 30 Hz (the same amplitude): two lines the 5 Hz average
    keeps apart, so the energy is both lines', 2 x A^2/2; in contact as in forging."""
    phases = detect_phases(weld)
    base = {k: np.asarray(v) for k, v in weld.channels.items()}
    a = 0.2 * float(np.std(weld[SIGNAL]))
    for phase in ("forging", "contact"):
        rec = with_added(weld, SIGNAL, _hunt(weld, phases, a, 0.0, 20.0, phase))
        other = {**base, SIGNAL: base[SIGNAL] + _hunt(weld, phases, a, 0.0, 30.0, phase)}
        late = {**base, SIGNAL: base[SIGNAL] + _hunt(weld, phases, a, 2.0, 20.0, phase)}
        unit = (a / np.std(rec[SIGNAL])) ** 2 / 2 * phases.mask(phase, weld.time_s).mean()
        assert _forging_energy(rec, phases, other, phase) == pytest.approx(2 * unit, rel=0.1)
        assert _forging_energy(rec, phases, late, phase) < 0.05 * unit


def test_the_driven_phases_are_still_compared_sample_by_sample(weld):
    """The same late oscillation in conditioning is a mismatch of its full size, 3 A^2/2."""
    phases = detect_phases(weld)
    base = {k: np.asarray(v) for k, v in weld.channels.items()}
    t = weld.time_s
    cond = phases.mask("conditioning", t)
    a = 0.2 * float(np.std(weld[SIGNAL]))
    rec = with_added(weld, SIGNAL, np.where(cond, a * np.sin(2 * np.pi * HUNT_HZ * t), 0.0))
    late = {**base, SIGNAL: base[SIGNAL] + np.where(cond, a * np.sin(2 * np.pi * HUNT_HZ * t
                                                                     + 2 * np.pi / 3), 0.0)}  # fmt: skip
    cells = weld_cells(rec, phases, late, load_machine()).energy
    got = sum(v for (s, ph, _), v in cells.items() if s == SIGNAL and ph == "conditioning")
    expect = 1.5 * a**2 * cond.mean() / np.std(rec[SIGNAL]) ** 2
    assert got == pytest.approx(expect, rel=0.05)


def test_the_objective_keeps_offset_and_trend_of_the_held_phases_only(weld):
    """In forging the objective's rows are the residual's least-squares offset and trend:
    a ramp (offset + trend) keeps all of itself, a hunting on top adds almost nothing (its
    projection on a line over 14 periods; sample by sample it doubles the rows' norm); the
    driven phases' rows are the calibration's residual unchanged."""
    phases = detect_phases(weld)
    base = {k: np.asarray(v) for k, v in weld.channels.items()}
    ramp = _forging_ramp(weld, phases)
    hunt = _hunt(weld, phases, 0.2 * float(np.std(weld[SIGNAL])), 0.0)
    hunting = plan_residuals(with_added(weld, SIGNAL, ramp + hunt), phases, load_machine())
    ramp_only = plan_residuals(with_added(weld, SIGNAL, ramp), phases, load_machine())
    labels = hunting.phase_labels()
    held = np.isin(labels, HELD_PHASES)
    got, plain = objective(hunting, base), residual_vector(hunting, base)
    np.testing.assert_array_equal(got[~held], plain[~held])
    assert held.any() and set(labels[held]) == {PHASES.index("contact"), PHASES.index("forging")}
    rows = labels == PHASES.index("forging")
    want, ramp_plain = objective(ramp_only, base)[rows], residual_vector(ramp_only, base)[rows]
    assert np.linalg.norm(want - ramp_plain) < 0.01 * np.linalg.norm(ramp_plain)
    assert np.linalg.norm(got[rows] - want) < 0.1 * np.linalg.norm(want)
    assert np.linalg.norm(plain[rows] - ramp_plain) > 1.5 * np.linalg.norm(ramp_plain)


def test_pooled_nrmse_is_eq_1_where_nothing_hunts_and_ignores_an_out_of_step_hunting(weld):
    """An error in conditioning only gives thesis eq 1's sqrt(sum e^2 / sum a^2) computed
    directly; the same plus a model hunting out of step in forging gives the same value."""
    phases = detect_phases(weld)
    base = {k: np.asarray(v) for k, v in weld.channels.items()}
    t = weld.time_s
    cond = phases.mask("conditioning", t)
    a = 0.2 * float(np.std(weld[SIGNAL]))
    err = np.where(cond, 0.5 * a + a * np.sin(2 * np.pi * HUNT_HZ * t), 0.0)
    hunt = _hunt(weld, phases, a, 0.0)
    rec = with_added(weld, SIGNAL, err + hunt)
    late = {**base, SIGNAL: base[SIGNAL] + _hunt(weld, phases, a, 2 * np.pi / 3)}
    direct = np.sqrt(np.sum(err**2) / np.sum(rec[SIGNAL] ** 2))
    got = pooled_nrmse([rec], [weld_cells(rec, phases, late, load_machine())])[SIGNAL]
    assert got == pytest.approx(direct, rel=0.02)
    sample_wise = np.sqrt(np.sum((rec[SIGNAL] - late[SIGNAL]) ** 2) / np.sum(rec[SIGNAL] ** 2))
    assert sample_wise > 1.2 * direct


def test_lost_samples_in_a_held_phase_stay_out_of_its_offset_and_trend(weld):
    """A fifth of forging lost (NaN) in the recording: those rows stay 0, and the offset and
    trend are the ones the kept rows give (the same ramp, every sample kept)."""
    phases = detect_phases(weld)
    base = {k: np.asarray(v) for k, v in weld.channels.items()}
    forging = phases.mask("forging", weld.time_s)
    ramp = _forging_ramp(weld, phases)
    full = with_added(weld, SIGNAL, ramp)
    lost = np.flatnonzero(forging)[: forging.sum() // 5]
    gappy = with_added(full, SIGNAL, np.zeros_like(weld.time_s))
    gappy.channels[SIGNAL][lost] = np.nan
    plan_full = plan_residuals(full, phases, load_machine())
    plan_gap = plan_residuals(gappy, phases, load_machine())
    k = plan_gap.signals.index(SIGNAL)
    n = len(plan_gap.phase)
    rows = np.flatnonzero(plan_gap.phase == PHASES.index("forging"))
    gap = objective(plan_gap, base)[k * n : (k + 1) * n][rows]
    whole = objective(plan_full, base)[k * n : (k + 1) * n][rows]
    kept = plan_gap.low[SIGNAL].factor[rows] > 0
    assert (~kept).sum() > 10 and np.all(gap[~kept] == 0.0)
    # the kept rows' factor differs (fewer samples, another std): compare the shapes
    scale = plan_gap.low[SIGNAL].factor[rows][kept][0] / plan_full.low[SIGNAL].factor[rows][0]
    np.testing.assert_allclose(
        gap[kept], scale * whole[kept], rtol=0.01, atol=1e-3 * np.abs(whole).max()
    )


def test_independent_rows_count_two_per_held_phase_and_signal(weld):
    phases = detect_phases(weld)
    plan = plan_residuals(weld, phases, load_machine())
    driven = int(np.sum(~np.isin(plan.phase, HELD_PHASES)))
    assert independent_rows(plan) == len(plan.signals) * (driven + 2 * 2)
