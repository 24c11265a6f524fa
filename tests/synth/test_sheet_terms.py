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


def test_every_plant_term_of_a_sheet_reaches_the_plant():
    """Not only the first four: seal and resonator friction, weld hysteresis, sensor offsets,
    pressure-sensor lag and compliance a sheet switches on are the plant's entries too."""
    model = load_model().with_params(
        {"terms.seal-friction.coulomb_n": 2e3, "terms.seal-friction.viscous_n_s_m": 1e3,
         "terms.resonator-piston-friction.nitrogen_coulomb_n": 800.0,
         "terms.resonator-piston-friction.piston_coulomb_n": 1e3,
         "terms.weld-friction-hysteresis.lag_s": 2e-4,
         "terms.sensor-offset.resonator_x1_m": 1e-4,
         "terms.pressure-sensor-lag.tau_s": 3e-4,
         "terms.structural-compliance.compliance_m_n": 2e-10}
    )  # fmt: skip
    values = E.sheet_values(model.machine)
    assert values == pytest.approx(
        {"seal_coulomb_n": 2e3, "seal_viscous_n_s_m": 1e3, "n2_friction_n": 800.0,
         "resonator_seal_n": 1e3, "weld_lag_s": 2e-4, "position_offset_m": 0.0,
         "resonator_x1_offset_m": 1e-4, "resonator_x2_offset_m": 0.0,
         "pressure_sensor_tau_s": 3e-4, "compliance_m_n": 2e-10, "compliance_damping": 0.05}
    )  # fmt: skip


def test_term_shapes_and_terms_the_plant_lacks_are_refused():
    stribeck = load_model().with_params({"terms.seal-friction.stribeck_n": 1e3})
    with pytest.raises(LfwError, match="stribeck_n = 1000, but the synthetic plant holds it at 0"):
        E.sheet_values(stribeck.machine)
    leak = load_model().with_params({"terms.valve-leakage.null_leakage_m3_s": 1e-5})
    with pytest.raises(LfwError, match="no 'valve-leakage' physics"):
        E.sheet_values(leak.machine)


def test_a_position_feedback_gain_of_the_sheet_adds_to_the_machines():
    """sensor-gain reaches the plant's position calibration, on top of the machine's own
    spread (both are small relative gains: they add)."""
    model = load_model().with_params({"terms.sensor-gain.position_gain": -1e-3})
    assert E.sheet_values(model.machine) == {"position_gain": -1e-3}
    assert E.merge({"position_gain": -1e-3}, {"position_gain": 4e-4}) == {
        "position_gain": pytest.approx(-6e-4)
    }
