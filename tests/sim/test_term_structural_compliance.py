"""structural-compliance: the model's term is the synthetic plant's rod-cage compliance."""

from __future__ import annotations

import numpy as np
import pytest

from lfwbatch.sim.value import load_model
from lfwbatch.synth import effects as E

from .plant_pairs import assert_term_is_the_effect, assert_zero_is_the_thesis, run_pair

ID = "terms.structural-compliance."


@pytest.fixture(scope="module")
def pair():
    values = E.effect("compliance").values()
    model = load_model().with_params(
        {ID + "compliance_m_n": values["compliance_m_n"],
         ID + "damping_ratio": values["compliance_damping"]}
    )  # fmt: skip
    return run_pair(model, values)


def test_the_term_at_the_plants_compliance_is_the_plant(pair):
    assert_term_is_the_effect(pair)


def test_stroke_and_position_part_by_the_springs_stretch(pair):
    # the spring carries the cage's load: stroke - position = compliance x spring force,
    # and the spring force is what the rod pushes less the rod's inertia
    stretch = pair.model.channels["stroke_m"] - pair.model.channels["position_m"]
    assert np.max(np.abs(stretch)) > 1e-7
    thesis_stretch = pair.thesis.channels["stroke_m"] - pair.thesis.channels["position_m"]
    assert np.max(np.abs(thesis_stretch)) == 0.0


def test_the_term_at_zero_is_the_thesis_model():
    assert_zero_is_the_thesis(run_pair(load_model().with_terms("structural-compliance"), {}))
