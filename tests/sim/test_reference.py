"""The compiled runner against solve_ivp on the unreduced equations (issue 3, Numerics)."""

from __future__ import annotations

import numpy as np
import pytest

from lfwbatch.sim.model import OUTPUTS, THESIS_MODEL
from lfwbatch.sim.reference import reference_run
from lfwbatch.sim.run import DEFAULT_SUBSTEPS, run_inputs, setpoint_inputs

from .conftest import short_recipe

TOLERANCE = 0.005  # RMS error per channel as a share of its standard deviation


@pytest.mark.slow
def test_runner_matches_radau_reference_through_ramp_up(machine, blisk_a, record_time):
    """0.55 s: contact, the whole 0.3 s ramp up and the start of the hold, rtol 1e-8."""
    t = record_time(0.55)
    inputs = setpoint_inputs(short_recipe(machine), machine, t)
    ep = np.zeros(0)
    ref = reference_run(THESIS_MODEL, blisk_a, ep, inputs, method="Radau", rtol=1e-8)
    fast = run_inputs(THESIS_MODEL, blisk_a, ep, inputs, t, substeps=DEFAULT_SUBSTEPS)
    assert fast.ok
    for i, name in enumerate(OUTPUTS):
        err = np.sqrt(np.mean((fast.channels[name] - ref[:, i]) ** 2))
        scale = np.std(ref[:, i])
        assert scale > 0, name
        assert err <= TOLERANCE * scale, f"{name}: RMS error {err:.3g} > 0.5 % of std {scale:.3g}"
