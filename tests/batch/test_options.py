"""The batch options' defaults are the model's own (options.py keeps the model's import off
the light paths, so it spells them as literals)."""

from __future__ import annotations

from lfwbatch.batch.options import SimulateOptions
from lfwbatch.sim.value import DEFAULT_SUBSTEPS


def test_default_substeps_are_the_models():
    assert SimulateOptions().substeps == DEFAULT_SUBSTEPS
