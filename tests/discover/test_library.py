"""The candidate library: ids, terms and parameters the model knows."""

from __future__ import annotations

import re

from lfwbatch.discover.library import library
from lfwbatch.sim.terms import TERMS
from lfwbatch.sim.value import load_model


def test_every_candidate_is_a_registered_term_with_settable_parameters():
    model = load_model()
    for c in library():
        assert c.term in TERMS
        assert re.fullmatch(r"[a-z]+(-[a-z]+)*", c.effect)
        assert c.explanation and c.tells_apart
        for p in c.params:
            assert p.low <= p.probe <= p.high
            model.with_terms(c.term).with_params(p.values(p.probe))  # raises when unknown


def test_effect_ids_are_unique():
    ids = [c.effect for c in library()]
    assert len(ids) == len(set(ids))
