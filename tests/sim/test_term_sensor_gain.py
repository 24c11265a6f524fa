"""sensor-gain: the cage position transducer's gain error, against the plant and by hand."""

from __future__ import annotations

import numpy as np
import pytest

from lfwbatch.machine import load_machine
from lfwbatch.sim.value import load_model

from .conftest import short_recipe
from .plant_pairs import assert_term_is_the_effect, assert_zero_is_the_thesis, run_pair

GAIN = "terms.sensor-gain.position_gain"


def _amplitude(t: np.ndarray, y: np.ndarray, f_hz: float) -> float:
    """Amplitude [m] of the ``f_hz`` sine in ``y`` (least squares with a mean)."""
    w = 2.0 * np.pi * f_hz * t
    basis = np.column_stack([np.sin(w), np.cos(w), np.ones_like(t)])
    a, b, _ = np.linalg.lstsq(basis, y, rcond=None)[0]
    return float(np.hypot(a, b))


def test_a_gain_error_moves_the_cage_by_the_command_over_one_plus_gain():
    """Independent of the plant: the loop holds the *reading* y·(1 + g) on the command, so
    in the hold the cage (the actuator LVDT, ``stroke_m``) oscillates at the thesis
    model's amplitude divided by (1 + g), while the reading (``position_m``) keeps it."""
    g = 0.01
    pair = run_pair(load_model().with_params({GAIN: g}), {"position_gain": g}, hold_s=0.4)
    machine = load_machine()
    c, sp = machine.component("blisk-a"), short_recipe(machine, "blisk-a", 0.4)
    t = pair.model.time_s
    start = sp.contact_s + sp.ramp_up_s + 0.2  # the amplitude settled in the hold
    periods = int((sp.hold_s - 0.2) * c.frequency_hz)
    hold = (t >= start) & (t < start + periods / c.frequency_hz)  # whole periods
    amp = {
        (run, ch): _amplitude(t[hold], getattr(pair, run).channels[ch][hold], c.frequency_hz)
        for run in ("model", "thesis")
        for ch in ("stroke_m", "position_m")
    }
    assert amp["model", "stroke_m"] / amp["thesis", "stroke_m"] == pytest.approx(
        1.0 / (1.0 + g), abs=0.05 * g
    )
    assert amp["model", "position_m"] / amp["thesis", "position_m"] == pytest.approx(
        1.0, abs=0.05 * g
    )


def test_the_term_at_the_plants_gain_is_the_plant():
    pair = run_pair(load_model().with_params({GAIN: -3e-3}), {"position_gain": -3e-3})
    assert_term_is_the_effect(pair)


def test_gain_and_offset_read_as_the_plants_feedback():
    """y·(1 + g) + offset: sensor-gain is composed before sensor-offset."""
    model = load_model().with_params({GAIN: 4e-3, "terms.sensor-offset.position_m": 5e-5})
    pair = run_pair(model, {"position_gain": 4e-3, "position_offset_m": 5e-5})
    assert_term_is_the_effect(pair)


def test_the_term_at_zero_is_the_thesis_model():
    assert_zero_is_the_thesis(run_pair(load_model().with_terms("sensor-gain"), {}))
