"""weld-friction-hysteresis: the model's term is the synthetic plant's weld hysteresis."""

from __future__ import annotations

import numpy as np

from lfwbatch.sim.value import load_model
from lfwbatch.synth import effects as E

from .plant_pairs import assert_term_is_the_effect, assert_zero_is_the_thesis, run_pair

LAG = "terms.weld-friction-hysteresis.lag_s"


def test_the_term_at_the_plants_lag_is_the_plant():
    values = E.effect("weld-hysteresis").values()
    pair = run_pair(load_model().with_params({LAG: values["weld_lag_s"]}), values)
    assert_term_is_the_effect(pair)
    # its own channel, the lagged sliding velocity, swings with the oscillation
    lagged = pair.model.channels["weld_velocity_lagged_m_s"]
    assert np.max(np.abs(lagged)) > 0.1


def test_the_term_at_zero_is_the_thesis_model():
    pair = run_pair(load_model().with_terms("weld-friction-hysteresis"), {})
    assert_zero_is_the_thesis(pair)
