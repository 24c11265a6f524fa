"""The residual decomposition against independently built residuals (known energies)."""

from __future__ import annotations

import numpy as np
import pytest

from lfwbatch.discover.locate import Cell, WeldCells, located, weld_cells
from lfwbatch.io.phases import detect_phases
from lfwbatch.machine import load_machine
from tests.modelwelds import model_weld, with_added


@pytest.fixture(scope="module")
def weld():
    return model_weld(0, noise=False)


def test_offset_and_amplitude_error_land_in_their_kinds(weld):
    """A constant c and an in-phase sine a*m/|m| in conditioning give c^2 and a^2/2 (in
    units of the signal's variance, times the phase's share of the weld)."""
    phases = detect_phases(weld)
    model = {k: np.asarray(v) for k, v in weld.channels.items()}
    t = weld.time_s
    s = "force_n"
    cond = phases.mask("conditioning", t)
    frac = cond.sum() / len(t)
    f0 = phases.frequency_hz
    std = np.std(weld[s])
    # the model's fundamental in conditioning, as a unit-amplitude wave
    m = model[s][cond] - model[s][cond].mean()
    design = np.column_stack([np.cos(2 * np.pi * f0 * t[cond]), np.sin(2 * np.pi * f0 * t[cond])])
    cs, *_ = np.linalg.lstsq(design, m, rcond=None)
    unit = design @ cs / np.hypot(*cs)
    extra = np.zeros_like(t)
    extra[cond] = std * (0.2 + 0.1 * unit)
    rec = with_added(weld, s, extra)
    cells = weld_cells(rec, phases, model, load_machine()).energy
    k = (std / np.std(rec[s])) ** 2  # energies are in units of the recording's variance
    assert cells[(s, "conditioning", "offset")] == pytest.approx(0.04 * frac * k, rel=1e-3)
    amp = cells[(s, "conditioning", "fundamental-amplitude")]
    assert amp == pytest.approx(0.005 * frac * k, rel=1e-2)
    assert cells[(s, "conditioning", "fundamental-phase")] < 1e-3 * amp
    assert cells[(s, "forging", "offset")] < 1e-12


def test_cells_of_a_signal_add_up_to_its_nrmse_squared(weld):
    """Energies over every phase and kind are RMS(residual)^2 / std^2 (Parseval)."""
    phases = detect_phases(weld)
    model = {k: np.asarray(v) for k, v in weld.channels.items()}
    rng = np.random.default_rng(1)
    s = "actuator_p1_pa"
    extra = rng.normal(0, 1e5, len(weld.time_s)) + 3e4
    rec = with_added(weld, s, extra)
    cells = weld_cells(rec, phases, model, load_machine()).energy
    total = sum(v for (sig, _, _), v in cells.items() if sig == s)
    expect = np.mean(extra**2) / np.std(rec[s]) ** 2
    assert total == pytest.approx(expect, rel=0.02)


def test_a_cell_beyond_noise_but_within_spread_is_not_significant():
    def w(e):
        return WeldCells(
            "w",
            {("force_n", "conditioning", "offset"): e},
            {("force_n", "conditioning", "offset"): 0.0},
            {},
        )

    steady = located([w(0.04), w(0.041), w(0.039)])
    noisy = located([w(0.0), w(0.12), w(0.0)])
    assert isinstance(steady[0], Cell)
    assert steady[0].significant
    assert not noisy[0].significant


def test_noise_floor_is_the_recordings_own_noise(weld):
    """White noise of a known rms added to one recording (the sheet says otherwise) is the
    floor of that signal's cells: rms^2 / variance times the kind's share of the band and
    the phase's share of the weld (a fraction of the band for high-band)."""
    from lfwbatch.discover.locate import HIGH_BAND_HZ

    phases = detect_phases(weld)
    model = {k: np.asarray(v) for k, v in weld.channels.items()}
    s = "force_n"
    sigma = 2500.0  # N; the sheet's load cell says 161 N
    rng = np.random.default_rng(3)
    rec = with_added(weld, s, rng.normal(0.0, sigma, weld.time_s.size))
    cells = weld_cells(rec, phases, model, load_machine())
    frac = phases.mask("conditioning", weld.time_s).sum() / weld.time_s.size
    band = 1.0 - HIGH_BAND_HZ / (weld.sample_rate_hz / 2)
    expect = (sigma / np.std(rec[s])) ** 2 * band * frac
    assert cells.noise[(s, "conditioning", "high-band")] == pytest.approx(expect, rel=0.05)
