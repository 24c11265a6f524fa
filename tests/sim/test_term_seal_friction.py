"""seal-friction: the model's term is the synthetic plant's actuator seal friction."""

from __future__ import annotations

import numpy as np
import pytest

from lfwbatch.sim.value import load_model
from lfwbatch.synth import effects as E

from .plant_pairs import assert_term_is_the_effect, assert_zero_is_the_thesis, run_pair

ID = "terms.seal-friction."


def test_the_term_at_the_plants_values_is_the_plant():
    values = E.effect("seal-friction").values()
    model = load_model().with_params(
        {ID + "coulomb_n": values["seal_coulomb_n"],
         ID + "viscous_n_s_m": values["seal_viscous_n_s_m"]}
    )  # fmt: skip
    assert model.terms == ("seal-friction",)
    assert_term_is_the_effect(run_pair(model, values))


def test_the_term_at_zero_is_the_thesis_model():
    assert_zero_is_the_thesis(run_pair(load_model().with_terms("seal-friction"), {}))


def test_stribeck_friction_only_dissipates_and_fades_to_coulomb_at_speed():
    from lfwbatch.sim.model import THESIS_MODEL, VY
    from lfwbatch.sim.params import MOVING_MASS_KG

    model = load_model().with_params({ID + "coulomb_n": 2e3, ID + "stribeck_n": 3e3})
    c = model.machine.component("blisk-a")
    p = model.vector(c, c.amplitude_m, c.frequency_hz, c.forge_force_n)
    comp, ep, aux = model.composition, np.zeros(0), np.zeros(0)
    x = comp.initial_state(p, ep)

    def friction(v: float) -> float:
        """The term's force at velocity v [N]: the change of m*a it makes."""
        x[VY] = v
        a = comp.rhs(x, 0.0, 1e5, 1.5e-3, 200e5, p, ep, aux, np.zeros(len(x)))[1]
        a0 = THESIS_MODEL.rhs(x[: THESIS_MODEL.n_states], 0.0, 1e5, 1.5e-3, 200e5, p, ep,
                              aux, np.zeros(THESIS_MODEL.n_states))[1]  # fmt: skip
        return (a - a0) * p[MOVING_MASS_KG]

    speeds = [-0.5, -0.05, -0.01, -1e-3, 1e-3, 0.01, 0.05, 0.5]
    assert all(friction(v) * v < 0 for v in speeds)  # it only ever opposes the motion
    assert abs(friction(0.01)) > 4e3  # near breakaway: Coulomb plus most of the Stribeck
    assert abs(friction(0.5)) == pytest.approx(2e3, rel=1e-6)  # sliding: Coulomb alone
