"""pressure-sensor-lag: the model's term is the synthetic plant's pressure transducers."""

from __future__ import annotations

from lfwbatch.sim.value import load_model
from lfwbatch.synth import effects as E

from .plant_pairs import assert_term_is_the_effect, assert_zero_is_the_thesis, run_pair

TAU = "terms.pressure-sensor-lag.tau_s"


def test_the_term_at_the_plants_time_constant_is_the_plant():
    values = E.effect("pressure-sensor-lag").values()
    pair = run_pair(load_model().with_params({TAU: values["pressure_sensor_tau_s"]}), values)
    assert_term_is_the_effect(pair)
    # the machine moves as before: only the pressure channels change
    assert (pair.model.channels["position_m"] == pair.thesis.channels["position_m"]).all()


def test_the_term_at_zero_is_the_thesis_model():
    assert_zero_is_the_thesis(run_pair(load_model().with_terms("pressure-sensor-lag"), {}))
