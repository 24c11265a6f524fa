"""The 4th-stage sub-model against the valve's rating and flow continuity, not against its
own constant: the sheet's rated flow at the rated land drop, equal land flows, the RMS of
Q1B - Q1A derived by hand for spools that differ by a known factor."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lfwbatch.errors import RecordingError
from lfwbatch.machine import load_machine
from lfwbatch.predict.flows import (
    L_MIN_PER_M3_S,
    components,
    flow_difference,
    fourth_stage_flows,
    valve_flows,
    valve_parameters,
)


@pytest.fixture(scope="module")
def machine():
    return load_machine()


def test_full_opening_at_the_rated_land_drop_passes_the_rated_flow(machine):
    fs = machine.fourth_stage
    params = valve_parameters(machine, "a")
    ps = np.array([machine.supply.supply_pressure])
    p1 = ps - fs.rated_pressure_drop  # supply -> C1 land at the rated drop
    p2 = np.array([machine.supply.return_pressure + fs.rated_pressure_drop])
    q1, q2 = valve_flows(np.array([fs.half_stroke]), p1, p2, ps, params)
    # Table 4: 1500 l/min rated flow; the regularised root is within 0.03 % at 35 bar.
    assert q1[0] == pytest.approx(fs.rated_flow, rel=1e-3)
    assert q2[0] == pytest.approx(q1[0], rel=1e-9)  # equal drops, equal land flows
    # reversed spool: C1 drains to return at the same drop, C2 fills from supply
    p1r = np.array([machine.supply.return_pressure + fs.rated_pressure_drop])
    p2r = ps - fs.rated_pressure_drop
    q1r, q2r = valve_flows(np.array([-fs.half_stroke]), p1r, p2r, ps, params)
    assert q1r[0] == pytest.approx(-fs.rated_flow, rel=1e-3)
    assert q2r[0] == pytest.approx(-fs.rated_flow, rel=1e-3)


def test_flow_scales_with_the_root_of_the_drop_and_saturates_at_full_stroke(machine):
    fs = machine.fourth_stage
    params = valve_parameters(machine, "b")
    ps = np.full(3, machine.supply.supply_pressure)
    drop = 4 * fs.rated_pressure_drop  # four times the drop: twice the flow
    p1 = ps - drop
    p2 = np.full(3, machine.supply.return_pressure + drop)
    spool = np.array([0.5, 1.0, 2.0]) * fs.half_stroke  # 2 x half stroke is clipped
    q1, _ = valve_flows(spool, p1, p2, ps, params)
    assert q1 / fs.rated_flow == pytest.approx([1.0, 2.0, 2.0], rel=2e-3)


def test_weld_flow_difference_matches_a_hand_derivation(machine, weld_factory):
    weld = weld_factory()
    eps = 0.02
    fs = machine.fourth_stage
    mid = 0.5 * (machine.supply.supply_pressure + machine.supply.return_pressure)
    half_drop = 0.5 * (machine.supply.supply_pressure - machine.supply.return_pressure)
    channels = dict(weld.channels)
    spool = np.clip(channels["valve_a_spool_m"], -0.9 * fs.half_stroke, 0.9 * fs.half_stroke)
    channels["valve_a_spool_m"] = spool
    channels["valve_b_spool_m"] = spool * (1 + eps)
    channels["actuator_p1_pa"] = np.full_like(spool, mid)
    channels["actuator_p2_pa"] = np.full_like(spool, mid)
    del channels["supply_pressure_pa"]
    weld = dataclasses.replace(weld, channels=channels)
    fd = flow_difference(weld, machine)
    # Both lands see (Ps - Pr)/2 whatever the sign, so Q1 = k x/S sqrt((Ps - Pr)/2) with
    # k = rated flow / sqrt(rated drop) (Table 4), and Q1B - Q1A = eps * Q1A.
    from lfwbatch.io.phases import detect_phases

    mask = detect_phases(weld).mask("oscillation", weld.time_s)
    k = fs.rated_flow / np.sqrt(fs.rated_pressure_drop)
    q1a = k * spool[mask] / fs.half_stroke * np.sqrt(half_drop)
    expected_rms = eps * np.sqrt(np.mean(q1a**2)) * L_MIN_PER_M3_S
    assert fd.rms_l_min == pytest.approx(expected_rms, rel=2e-3)
    assert fd.mean_l_min == pytest.approx(eps * np.mean(q1a) * L_MIN_PER_M3_S, abs=1e-3)
    assert fd.supply_from == "sheet"
    # d = eps * Q1A exactly: all of it in phase with valve A's flow, none in quadrature
    assert fd.inphase_l_min == pytest.approx(expected_rms, rel=2e-3)
    assert abs(fd.quadrature_l_min) < 0.02 * fd.inphase_l_min


def test_identical_spools_give_no_difference_and_swapping_flips_it(machine, weld_factory):
    weld = weld_factory()
    same = dict(weld.channels, valve_b_spool_m=weld["valve_a_spool_m"])
    fd = flow_difference(dataclasses.replace(weld, channels=same), machine)
    assert fd.rms_l_min == 0.0 and fd.supply_from == "recording"
    f = fourth_stage_flows(weld, machine)
    swapped = dict(weld.channels, valve_a_spool_m=weld["valve_b_spool_m"],
                   valve_b_spool_m=weld["valve_a_spool_m"])  # fmt: skip
    g = fourth_stage_flows(dataclasses.replace(weld, channels=swapped), machine)
    np.testing.assert_allclose(g.difference, -f.difference, rtol=0, atol=1e-15)


def test_recorded_supply_is_used_where_present(machine, weld_factory):
    weld = weld_factory()
    low = dict(weld.channels, supply_pressure_pa=np.full(weld.time_s.size, 150e5))
    a = fourth_stage_flows(weld, machine)
    b = fourth_stage_flows(dataclasses.replace(weld, channels=low), machine)
    assert a.supply_from == b.supply_from == "recording"
    opening = weld["valve_a_spool_m"] > 1e-4  # supply -> C1: less supply, less flow
    assert np.all(b.q1a[opening] < a.q1a[opening])


def test_a_weld_without_spool_positions_is_an_error_naming_them(machine, weld_factory):
    weld = weld_factory()
    channels = {k: v for k, v in weld.channels.items() if k != "valve_b_spool_m"}
    with pytest.raises(RecordingError, match="valve_b_spool_m"):
        flow_difference(dataclasses.replace(weld, channels=channels), machine)


def test_components_split_a_signal_into_in_phase_and_quadrature():
    t = np.arange(0, 2.0, 1 / 2048)
    r = np.sin(2 * np.pi * 50 * t)
    # the Hilbert transform of sin is -cos, so d = 0.3 r + 0.2 H(r)
    d = 0.3 * r - 0.2 * np.cos(2 * np.pi * 50 * t)
    inphase, quadrature = components(d, r)
    rms = np.sqrt(0.5)
    assert inphase == pytest.approx(0.3 * rms, rel=1e-3)
    assert quadrature == pytest.approx(0.2 * rms, rel=1e-3)
