"""sensor-offset: the model's term is the synthetic plant's position transducer offsets."""

from __future__ import annotations

import numpy as np
import pytest

from lfwbatch.sim.value import load_model
from lfwbatch.synth import effects as E

from .plant_pairs import assert_term_is_the_effect, assert_zero_is_the_thesis, run_pair

ID = "terms.sensor-offset."


def test_the_term_at_the_plants_offsets_is_the_plant():
    values = E.effect("resonator-offset").values()
    model = load_model().with_params(
        {ID + "resonator_x1_m": values["resonator_x1_offset_m"],
         ID + "resonator_x2_m": values["resonator_x2_offset_m"]}
    )  # fmt: skip
    assert_term_is_the_effect(run_pair(model, values))


def test_a_position_feedback_offset_moves_the_cage_as_in_the_plant():
    pair = run_pair(
        load_model().with_params({ID + "position_m": 5e-5}), {"position_offset_m": 5e-5}
    )
    assert_term_is_the_effect(pair)
    # the loop holds the reading on the command: the actuator's LVDT shows the shift
    shift = pair.model.channels["stroke_m"] - pair.thesis.channels["stroke_m"]
    assert np.median(shift) == pytest.approx(-5e-5, rel=0.05)


def test_the_term_at_zero_is_the_thesis_model():
    assert_zero_is_the_thesis(run_pair(load_model().with_terms("sensor-offset"), {}))
