"""spool-friction: the sheet's spool viscous friction is the synthetic plant's."""

from __future__ import annotations

from lfwbatch.sim.terms import TERMS, fit_params
from lfwbatch.sim.value import load_model
from lfwbatch.synth import effects as E

from .plant_pairs import assert_term_is_the_effect, run_pair


def test_the_spool_friction_at_the_plants_values_is_the_plant():
    values = E.effect("valve-viscous").values()
    model = load_model().with_params(
        {"third_stage.viscous_friction": values["spool3_viscous_n_s_m"],
         "fourth_stage.viscous_friction": values["spool4_viscous_n_s_m"]}
    )  # fmt: skip
    assert model.terms == ("spool-friction",)
    assert_term_is_the_effect(run_pair(model, values))


def test_its_fit_parameters_are_per_valve_and_settable():
    names = [p.name for p in fit_params(TERMS["spool-friction"])]
    assert "fourth_stage.valve_b.viscous_friction" in names
    model = load_model().with_params(dict.fromkeys(names, 1.0))
    assert model.value("third_stage.valve_a.viscous_friction") == 1.0
