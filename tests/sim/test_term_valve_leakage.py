"""valve-leakage: the lands' clearance flow pulls blocked chambers to the orifice balance.

No synthetic-plant effect has null leakage, so the check is a consequence the code does
not state: with the spools at null the two land leaks of each chamber (supply in, return
out, equal orifices) balance where the chamber sits midway between supply and return. The
model's chambers start at the sheet's 150 bar; in the contact phase (command 0, spools near
null) the leaking model must settle them at (Ps + Pr)/2 = 103 bar, the thesis model not.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from lfwbatch.machine import load_machine
from lfwbatch.sim.run import run_inputs, setpoint_inputs
from lfwbatch.sim.value import load_model

from .conftest import short_recipe
from .plant_pairs import assert_zero_is_the_thesis, run_pair


def _contact_pressures(model):
    machine = load_machine()
    c = machine.component("blisk-a")
    sp = dataclasses.replace(short_recipe(machine, "blisk-a", 0.1), contact_s=0.6)
    t = np.arange(int(0.55 * 2048)) / 2048
    p = model.vector(c, c.amplitude_m, c.frequency_hz, c.forge_force_n)
    result = run_inputs(model.composition, p, np.zeros(0), setpoint_inputs(sp, machine, t), t)
    assert result.ok
    ch = result.channels
    return 0.5 * (ch["actuator_p1_pa"] + ch["actuator_p2_pa"])


def test_null_leakage_settles_blocked_chambers_midway_between_supply_and_return():
    # 20 l/min per valve: a chamber time constant of about 0.05 s
    leaky = load_model().with_params({"terms.valve-leakage.null_leakage_m3_s": 3.3e-4})
    mean = _contact_pressures(leaky)
    assert abs(mean[-1] - 103e5) < 1e5  # within 1 bar of (200 + 6)/2 bar
    assert abs(_contact_pressures(load_model())[-1] - 150e5) < 1e5  # the thesis: no leak


def test_the_term_at_zero_is_the_thesis_model():
    assert_zero_is_the_thesis(run_pair(load_model().with_terms("valve-leakage"), {}))
