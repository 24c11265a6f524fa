"""resonator-piston-friction: the model's term is the synthetic plant's resonator friction."""

from __future__ import annotations

from lfwbatch.sim.value import load_model
from lfwbatch.synth import effects as E

from .plant_pairs import assert_term_is_the_effect, assert_zero_is_the_thesis, run_pair

ID = "terms.resonator-piston-friction."


def test_the_term_at_the_plants_values_is_the_plant():
    values = E.effect("resonator-friction").values()
    model = load_model().with_params(
        {ID + "nitrogen_coulomb_n": values["n2_friction_n"],
         ID + "piston_coulomb_n": values["resonator_seal_n"]}
    )  # fmt: skip
    assert_term_is_the_effect(run_pair(model, values))


def test_the_term_at_zero_is_the_thesis_model():
    assert_zero_is_the_thesis(run_pair(load_model().with_terms("resonator-piston-friction"), {}))
