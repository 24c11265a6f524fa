"""The synthetic plant honours the physics terms a sheet switches on, like the model."""

from __future__ import annotations

import pytest

from lfwbatch.errors import LfwError
from lfwbatch.sim.value import load_model
from lfwbatch.synth import effects as E


def test_the_packaged_sheet_adds_nothing_to_the_plant(machine):
    assert E.sheet_values(machine) == {}


def test_per_valve_lap_hysteresis_and_supply_drop_reach_the_plant():
    model = load_model().with_params(
        {"fourth_stage.valve_b.overlap": 0.3, "third_stage.hysteresis": 0.4,
         "supply.supply_pressure_drop": 15e5}
    )  # fmt: skip
    values = E.sheet_values(model.machine)
    assert values["lap_a"] == 0.0 and values["lap_b"] == pytest.approx(0.003)
    assert values["hysteresis_a"] == values["hysteresis_b"] == pytest.approx(0.002)
    # 15 bar at both valves' rated flow (2 x 25 l/s): k = 15e5 / 0.05^2
    assert values["supply_drop_pa_s2_m6"] == pytest.approx(15e5 / 0.05**2)
    assert values["supply_drop_tau_s"] == 2e-3


def test_flow_forces_the_plant_cannot_represent_are_refused():
    model = load_model().with_params({"fourth_stage.valve_b.flow_force_per_land_1": 4e-4})
    with pytest.raises(LfwError, match="one flow-force coefficient"):
        E.sheet_values(model.machine)
    same = load_model().with_params(
        {"fourth_stage.flow_force_per_land_1": 4e-4, "fourth_stage.flow_force_per_land_2": 4e-4}
    )
    assert E.sheet_values(same.machine) == {"flow_force_n_pa": 4e-4}
