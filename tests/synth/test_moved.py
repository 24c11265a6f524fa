"""The moved-plant case: values moved 10-30 % from the sheet, fixed by the seed, exact."""

from __future__ import annotations

from lfwbatch.machine import load_machine
from lfwbatch.synth.cases import case_specs
from lfwbatch.synth.moved import MOVE_RANGE, moved_keys, plant_spread, sheet_value
from lfwbatch.synth.variation import machine_spread


def test_every_weld_carries_the_same_moved_values_fixed_by_the_seed():
    machine = load_machine()
    specs = case_specs("moved-plant", machine, n=3, seed=4)
    moved = dict(specs[0].moved)
    assert set(moved) == set(moved_keys(machine))
    assert all(dict(s.moved) == moved for s in specs)
    for key, value in moved.items():
        change = abs(value / sheet_value(machine, key) - 1.0)
        assert MOVE_RANGE[0] <= change <= MOVE_RANGE[1], key
    assert dict(case_specs("moved-plant", machine, n=1, seed=4)[0].moved) == moved
    assert dict(case_specs("moved-plant", machine, n=1, seed=5)[0].moved) != moved
    assert case_specs("nominal", machine, n=1, seed=4)[0].moved == ()


def test_the_moved_plant_has_no_other_parameter_spread():
    spread = plant_spread(machine_spread(load_machine(), "LF60-1"))
    assert spread.parameter_factors == {}
    assert spread.ep_values["flow_gain_a"] == spread.ep_values["flow_gain_b"] == 0.0
    assert spread.calibration  # the sensors keep their calibration
