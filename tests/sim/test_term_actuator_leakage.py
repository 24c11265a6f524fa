"""actuator-leakage: the sheet's orifice bleed is the synthetic plant's cross-port bleed."""

from __future__ import annotations

from lfwbatch.sim.model import THESIS_MODEL
from lfwbatch.sim.value import load_model
from lfwbatch.synth import effects as E

from .plant_pairs import assert_term_is_the_effect, run_pair


def test_the_bleed_at_the_plants_coefficient_is_the_plant():
    values = E.effect("cross-port-bleed").values()
    model = load_model().with_params({"actuator.cross_port_bleed": values["bleed_m3_s_pa05"]})
    assert model.terms == ("actuator-leakage",)
    assert model.composition is THESIS_MODEL  # the thesis equations carry it: no compile
    assert_term_is_the_effect(run_pair(model, values))
