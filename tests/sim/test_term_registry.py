"""The term library: every term is described, bounded, off by default and fit-ready."""

from __future__ import annotations

import numpy as np
import pytest

from lfwbatch.errors import MachineSheetError
from lfwbatch.machine.sheet import KNOWN_UNITS
from lfwbatch.sim.terms import TERMS, fit_params
from lfwbatch.sim.value import load_model


@pytest.mark.parametrize("term_id", list(TERMS))
def test_each_term_is_described_and_its_parameters_bounded(term_id):
    term = TERMS[term_id]
    assert term.id == term_id and len(term.description) > 40
    params = fit_params(term)
    assert params, "a term a fit cannot change"
    for prm in params:
        assert prm.low <= prm.default <= prm.high, prm.name
        assert prm.unit and prm.description, prm.name
    # every sheet entry that switches the term on has bounds for a fit
    bounded = {prm.name for prm in term.entries}
    assert set(term.sheet_entries) <= bounded


@pytest.mark.parametrize("term_id", list(TERMS))
def test_each_fit_parameter_can_be_set_and_switches_its_term_on(term_id):
    base = load_model()
    c = base.machine.component("blisk-a")
    for prm in fit_params(TERMS[term_id]):
        value = prm.high if prm.default == 0.0 else 0.5 * (prm.default + prm.high)
        model = base.with_terms(term_id).with_params({prm.name: value})
        assert term_id in model.terms and model.value(prm.name) == value
        vector = model.vector(c, c.amplitude_m, c.frequency_hz, c.forge_force_n)
        assert np.all(np.isfinite(vector))


def test_a_value_outside_a_terms_bounds_is_refused_naming_it():
    with pytest.raises(MachineSheetError, match="terms.seal-friction.coulomb_n"):
        load_model().with_params({"terms.seal-friction.coulomb_n": -1.0})


def test_every_term_parameter_has_a_unit_a_sheet_accepts():
    """A fitted term is written to a sheet in its own unit (discovery's machine.toml):
    a unit the sheet reader does not know would make that sheet unloadable."""
    for term in TERMS.values():
        for prm in term.params:
            assert prm.unit in KNOWN_UNITS, (term.id, prm.name, prm.unit)
