"""Pack the machine sheet and a weld's set points into the flat parameter vector of the model.

The compiled model reads its parameters from one float64 array, indexed by the integer
constants below (compile-time constants for numba, run-time values in the array). Changing
a parameter is changing an array entry: calibration runs hundreds of simulations with
different vectors and never recompiles. All values are SI. The vector is an internal
detail: users name parameters by the sheet's ``section.key`` (:class:`lfwbatch.sim.value.Model`).

Layout: the machine-wide entries, then one block per servo valve (valve A, valve B) so that
the two valves may differ (per-valve sheet entries ``fourth_stage.valve_b.flow_constant``);
valve code reads ``p[q + KV4]`` with ``q`` its block's start. Physics terms
(:mod:`lfwbatch.sim.terms`) append their own blocks after :data:`N_PARAMS`.
"""

from __future__ import annotations

import numpy as np

from lfwbatch.machine import Component, Machine

#: Entries shared by the whole machine, then (from :data:`VALVE_A_PARAMS` on) one block of
#: :data:`VALVE_NAMES` per servo valve: valve A's and valve B's own pilot, 3rd and 4th stage.
GLOBAL_NAMES: tuple[str, ...] = (
    # supply and fluid
    "supply_pa", "return_pa", "bulk_modulus_pa", "dp_reg_pa", "atm_pa", "cav_abs_pa",
    # controller (per-sample gains already converted)
    "ctrl_rate_hz", "apc_gain", "apc_phase_rad", "apc_rate_1_s", "apc_freeze", "apc_reg_m2",
    "kp", "ki_sample", "kd_sample", "pos_full_scale_m", "integ_limit", "drive_limit",
    "kp4_1_m", "kp3", "load_kp", "load_ki_sample", "load_command_n",
    # actuator
    "act_area_m2", "act_half_stroke_m", "buffer_k", "buffer_c", "act_v0_m3", "act_leak",
    "act_bleed", "act_coulomb_n", "act_p0", "act_end_m",
    # resonator
    "res_a1_m2", "res_a2_m2", "res_leak", "res_v_m3", "res_v3_m3", "res_n", "res_p0_pa",
    "res_m2_kg",
    # mechanics and weld
    "moving_mass_kg", "fric_c_n", "fric_vscale", "mu_v0", "mu_max", "mu_v1_slope",
    "mu_falling", "mu_floor", "amp_tracker_m",
    # weld set points
    "amp_set_m", "freq_set_hz", "forge_set_n",
)  # fmt: skip
#: One servo valve's entries (offsets inside its block; valve code reads ``p[q + KV4]``).
VALVE_NAMES: tuple[str, ...] = (
    # pilot
    "kv_pilot", "pilot_wn", "pilot_zeta", "pilot_delay_s",
    # third stage
    "kv3", "a3_m2", "s3_m", "m3_kg", "v3_m3", "leak3", "b3", "stop3_k", "stop3_c", "p3_0",
    "q3_sat",
    # fourth stage
    "kv4", "a4_m2", "s4_m", "m4_kg", "v4_m3", "leak4", "b4", "stop4_k", "stop4_c", "p4_0",
    "lvdt4",
)  # fmt: skip
VALVES: tuple[str, ...] = ("valve_a", "valve_b")
N_GLOBAL = len(GLOBAL_NAMES)
N_VALVE_PARAMS = len(VALVE_NAMES)
#: Where valve A's and valve B's blocks start in the vector.
VALVE_A_PARAMS = N_GLOBAL
VALVE_B_PARAMS = N_GLOBAL + N_VALVE_PARAMS
VALVE_PARAMS: tuple[int, ...] = (VALVE_A_PARAMS, VALVE_B_PARAMS)
NAMES: tuple[str, ...] = GLOBAL_NAMES + tuple(
    f"{valve}.{name}" for valve in VALVES for name in VALVE_NAMES
)
IDX: dict[str, int] = {name: i for i, name in enumerate(NAMES)}
#: Length of the thesis model's vector; physics terms append their blocks after it.
N_PARAMS = len(NAMES)

# Integer constants for the compiled code, one per name (checked against the names in tests).
SUPPLY_PA = 0
RETURN_PA = 1
BULK_MODULUS_PA = 2
DP_REG_PA = 3
ATM_PA = 4
CAV_ABS_PA = 5
CTRL_RATE_HZ = 6
APC_GAIN = 7
APC_PHASE_RAD = 8
APC_RATE_1_S = 9
APC_FREEZE = 10
APC_REG_M2 = 11
KP = 12
KI_SAMPLE = 13
KD_SAMPLE = 14
POS_FULL_SCALE_M = 15
INTEG_LIMIT = 16
DRIVE_LIMIT = 17
KP4_1_M = 18
KP3 = 19
LOAD_KP = 20
LOAD_KI_SAMPLE = 21
LOAD_COMMAND_N = 22
ACT_AREA_M2 = 23
ACT_HALF_STROKE_M = 24
BUFFER_K = 25
BUFFER_C = 26
ACT_V0_M3 = 27
ACT_LEAK = 28
ACT_BLEED = 29
ACT_COULOMB_N = 30
ACT_P0 = 31
ACT_END_M = 32
RES_A1_M2 = 33
RES_A2_M2 = 34
RES_LEAK = 35
RES_V_M3 = 36
RES_V3_M3 = 37
RES_N = 38
RES_P0_PA = 39
RES_M2_KG = 40
MOVING_MASS_KG = 41
FRIC_C_N = 42
FRIC_VSCALE = 43
MU_V0 = 44
MU_MAX = 45
MU_V1_SLOPE = 46
MU_FALLING = 47
MU_FLOOR = 48
AMP_TRACKER_M = 49
AMP_SET_M = 50
FREQ_SET_HZ = 51
FORGE_SET_N = 52
# offsets inside a valve's block
KV_PILOT = 0
PILOT_WN = 1
PILOT_ZETA = 2
PILOT_DELAY_S = 3
KV3 = 4
A3_M2 = 5
S3_M = 6
M3_KG = 7
V3_M3 = 8
LEAK3 = 9
B3 = 10
STOP3_K = 11
STOP3_C = 12
P3_0 = 13
Q3_SAT = 14
KV4 = 15
A4_M2 = 16
S4_M = 17
M4_KG = 18
V4_M3 = 19
LEAK4 = 20
B4 = 21
STOP4_K = 22
STOP4_C = 23
P4_0 = 24
LVDT4 = 25


def indices(name: str) -> tuple[int, ...]:
    """Where ``name`` sits in the vector: one index for a machine-wide entry, two (valve A,
    valve B) for a valve entry such as ``kv4``; ``valve_b.kv4`` names one valve's."""
    if name in VALVE_NAMES:
        return tuple(IDX[f"{valve}.{name}"] for valve in VALVES)
    return (IDX[name],)


def valve_values(machine: Machine, valve: str) -> dict[str, float]:
    """One valve's block (:data:`VALVE_NAMES`) from its effective pilot, 3rd and 4th-stage
    entries (:meth:`lfwbatch.machine.Machine.stage`: the section with the valve's overrides)."""
    pilot = machine.stage("pilot", valve)
    t3 = machine.stage("third_stage", valve)
    t4 = machine.stage("fourth_stage", valve)
    return {
        "kv_pilot": pilot.flow_constant,
        "pilot_wn": pilot.natural_frequency,
        "pilot_zeta": pilot.damping_ratio,
        "pilot_delay_s": pilot.delay,
        "kv3": t3.flow_constant,
        "a3_m2": t3.spool_area,
        "s3_m": t3.half_stroke,
        "m3_kg": t3.spool_mass,
        "v3_m3": t3.end_volume,
        "leak3": t3.leakage,
        "b3": t3.viscous_friction,
        "stop3_k": t3.end_stop_stiffness,
        "stop3_c": t3.end_stop_damping,
        "p3_0": t3.starting_pressure,
        "q3_sat": t3.body_saturation_flow,
        "kv4": t4.flow_constant,
        "a4_m2": t4.spool_area,
        "s4_m": t4.half_stroke,
        "m4_kg": t4.spool_mass,
        "v4_m3": t4.end_volume,
        "leak4": t4.leakage,
        "b4": t4.viscous_friction,
        "stop4_k": t4.end_stop_stiffness,
        "stop4_c": t4.end_stop_damping,
        "p4_0": t4.starting_pressure,
        "lvdt4": t4.lvdt_gain,
    }


def pack(
    machine: Machine,
    component: Component,
    amplitude_m: float,
    frequency_hz: float,
    forge_set_n: float,
) -> np.ndarray:
    """The parameter vector for one weld: sheet values (each valve its own, see
    :func:`valve_values`), the component's resonator pre-charge [Pa] and the weld's set
    amplitude [m], frequency [Hz] and forge force [N]."""
    m = machine
    fs = m.controller.sample_rate
    c = m.controller
    act, res = m.actuator, m.resonator
    values = {
        "supply_pa": m.supply.supply_pressure,
        "return_pa": m.supply.return_pressure,
        "bulk_modulus_pa": m.fluid.bulk_modulus,
        "dp_reg_pa": m.fluid.orifice_regularisation_pressure,
        "atm_pa": m.fluid.atmospheric_pressure,
        "cav_abs_pa": m.fluid.cavitation_pressure_abs,
        "ctrl_rate_hz": fs,
        "apc_gain": c.apc_gain,
        "apc_phase_rad": c.apc_phase,
        "apc_rate_1_s": c.apc_adaptation_rate,
        "apc_freeze": c.apc_freeze_fraction,
        "apc_reg_m2": c.apc_regularisation,
        "kp": c.outer_kp,
        "ki_sample": c.outer_ki / fs,
        "kd_sample": c.outer_kd * fs,
        "pos_full_scale_m": c.position_error_full_scale,
        "integ_limit": c.integrator_limit,
        "drive_limit": c.drive_limit,
        "kp4_1_m": c.fourth_stage_kp,
        "kp3": c.third_stage_kp,
        "load_kp": c.load_kp,
        "load_ki_sample": c.load_ki / fs,
        "load_command_n": c.load_command,
        "act_area_m2": act.piston_area,
        "act_half_stroke_m": act.working_stroke / 2.0,
        "buffer_k": act.buffer_stiffness * act.buffer_force_constant,
        "buffer_c": act.buffer_damping,
        "act_v0_m3": act.oil_volume_total / 2.0,
        "act_leak": act.cross_piston_leakage,
        "act_bleed": act.cross_port_bleed,
        "act_coulomb_n": act.coulomb_friction,
        "act_p0": act.starting_pressure,
        "act_end_m": act.working_stroke / 2.0 + act.buffer_length,
        "res_a1_m2": res.piston_area,
        "res_a2_m2": res.nitrogen_piston_area,
        "res_leak": res.cross_piston_leakage,
        "res_v_m3": res.oil_volume,
        "res_v3_m3": res.nitrogen_volume,
        "res_n": res.polytropic_index,
        "res_p0_pa": component.resonator_precharge_pa,
        "res_m2_kg": res.nitrogen_piston_mass,
        "moving_mass_kg": act.piston_mass + res.piston_mass + m.mechanics.inner_cage_tooling_mass,
        "fric_c_n": m.mechanics.friction_constant,
        "fric_vscale": m.mechanics.friction_velocity_scale,
        "mu_v0": m.weld.v0,
        "mu_max": m.weld.mu_max,
        "mu_v1_slope": m.weld.v1_amplitude_slope,
        "mu_falling": m.weld.falling_slope,
        "mu_floor": m.weld.mu_floor,
        "amp_tracker_m": m.weld.amplitude_tracker_threshold,
        "amp_set_m": amplitude_m,
        "freq_set_hz": frequency_hz,
        "forge_set_n": forge_set_n,
    }
    for valve in VALVES:
        values.update({f"{valve}.{k}": v for k, v in valve_values(machine, valve).items()})
    p = np.empty(N_PARAMS)
    for name, value in values.items():
        p[IDX[name]] = value
    return p
