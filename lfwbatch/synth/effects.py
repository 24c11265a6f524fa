"""The synthetic plant's extra physics: the effect-parameter vector ``ep`` and the effects.

``ep`` holds, by the integer indices below, every number the plant (:mod:`lfwbatch.synth.plant`)
adds to the thesis model: the plant's constants (masses the rigid model lumps together),
the calibration of the two sensors the controller reads, and one or more magnitudes per
plant effect. An effect whose magnitude is 0 is absent; with every effect and calibration
at 0 the plant is the thesis model exactly (tests/synth/test_plant.py).

Each :class:`Effect` is a simplification the thesis states (or one a hydraulics engineer
would expect), switchable with a magnitude; ``defaults`` are the ep entries at magnitude 1,
chosen so that the effect's footprint on its most affected channel (``footprint``) is well
above that channel's sensor noise and below a tenth of its oscillation standard deviation.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from lfwbatch.errors import LfwError
from lfwbatch.machine import Machine

EP_NAMES: tuple[str, ...] = (
    # plant constants (from the sheet; not effects)
    "rod_mass_kg", "beyond_cell_kg", "mass_compensation_kg",
    # calibration of the sensors in the loop (position feedback, load cell)
    "position_gain", "position_offset_m", "force_gain", "force_offset_n",
    # structural compliance actuator rod <-> inner cage
    "compliance_m_n", "compliance_damping",
    # actuator seal friction
    "seal_coulomb_n", "seal_viscous_n_s_m",
    # valve spool viscous friction (3rd and 4th stage, both valves)
    "spool3_viscous_n_s_m", "spool4_viscous_n_s_m",
    # 4th-stage lap (fraction of half stroke, + overlap, - underlap) and flow gain, per valve
    "lap_a", "lap_b", "flow_gain_a", "flow_gain_b",
    # valve hysteresis: half width of the play on the valve input [normalised drive]
    "hysteresis_a", "hysteresis_b",
    # steady axial flow force on the 4th-stage spools [N/Pa at full opening]
    "flow_force_n_pa",
    # cross-port bleed across the actuator piston [m^3/s/Pa^0.5]
    "bleed_m3_s_pa05",
    # supply line: drop = k * Q^2 through a first-order lag
    "supply_drop_pa_s2_m6", "supply_drop_tau_s",
    # resonator friction: nitrogen pistons in their bores, main piston seal
    "n2_friction_n", "resonator_seal_n",
    # weld friction hysteresis: friction follows a lagged velocity (frictional memory)
    "weld_lag_s",
    # resonator nitrogen-piston position transducer offsets
    "resonator_x1_offset_m", "resonator_x2_offset_m",
    # first-order pressure transducers (actuator and resonator)
    "pressure_sensor_tau_s",
    # flow force of worn metering edges on the 4th-stage spool, per valve [N/Pa at full
    # opening], added to flow_force_n_pa (lfwbatch.synth.wear)
    "flow_force_wear_a_n_pa", "flow_force_wear_b_n_pa",
)  # fmt: skip
N_EP = len(EP_NAMES)
EP_IDX: dict[str, int] = {name: i for i, name in enumerate(EP_NAMES)}

# Integer constants for the compiled plant (checked against EP_NAMES in tests).
ROD_MASS_KG = 0
BEYOND_CELL_KG = 1
MASS_COMPENSATION_KG = 2
POSITION_GAIN = 3
POSITION_OFFSET_M = 4
FORCE_GAIN = 5
FORCE_OFFSET_N = 6
COMPLIANCE_M_N = 7
COMPLIANCE_DAMPING = 8
SEAL_COULOMB_N = 9
SEAL_VISCOUS_N_S_M = 10
SPOOL3_VISCOUS_N_S_M = 11
SPOOL4_VISCOUS_N_S_M = 12
LAP_A = 13
LAP_B = 14
FLOW_GAIN_A = 15
FLOW_GAIN_B = 16
HYSTERESIS_A = 17
HYSTERESIS_B = 18
FLOW_FORCE_N_PA = 19
BLEED_M3_S_PA05 = 20
SUPPLY_DROP_PA_S2_M6 = 21
SUPPLY_DROP_TAU_S = 22
N2_FRICTION_N = 23
RESONATOR_SEAL_N = 24
WELD_LAG_S = 25
RESONATOR_X1_OFFSET_M = 26
RESONATOR_X2_OFFSET_M = 27
PRESSURE_SENSOR_TAU_S = 28
FLOW_FORCE_WEAR_A_N_PA = 29
FLOW_FORCE_WEAR_B_N_PA = 30

#: Velocity scale of the Coulomb (tanh) friction of the actuator seals [m/s].
COULOMB_VELOCITY_M_S = 2e-3
#: Velocity scale of the resonator's Coulomb friction [m/s]: wider, so that near rest it
#: damps instead of sticking (a sticking nitrogen piston makes the load loop hunt).
RESONATOR_FRICTION_VELOCITY_M_S = 2e-2


def base_vector(machine: Machine) -> np.ndarray:
    """``ep`` with the plant constants from ``machine`` and every effect off."""
    ep = np.zeros(N_EP)
    ep[ROD_MASS_KG] = machine.actuator.piston_mass
    ep[BEYOND_CELL_KG] = machine.actuator.rod_mass_beyond_load_cell
    ep[MASS_COMPENSATION_KG] = machine.sensors.mass_compensation
    ep[SUPPLY_DROP_TAU_S] = 2e-3
    ep[COMPLIANCE_DAMPING] = 0.05
    return ep


#: Per model term the plant has, the ep entries of the term's vector block, in block order:
#: a name takes the block's value; a number is a shape the plant holds fixed (the block's
#: value must equal it); None is an entry the plant takes elsewhere (sheet masses) or that
#: does not act while another is fixed (the Stribeck velocity without a Stribeck force).
#: A term whose id is not here (or ``flow-force``, handled apart) has no plant counterpart
#: and is refused when it is not zero. Terms made of sheet entries only (cross-port bleed,
#: spool friction) reach the plant through ``p`` and have an empty block.
TERM_ENTRIES: dict[str, tuple[str | float | None, ...]] = {
    "spool-lap": ("lap_a", "lap_b"),
    "valve-hysteresis": ("hysteresis_a", "hysteresis_b"),
    "supply-drop": ("supply_drop_pa_s2_m6", "supply_drop_tau_s"),
    "seal-friction": ("seal_coulomb_n", "seal_viscous_n_s_m", 0.0, None, COULOMB_VELOCITY_M_S),
    "resonator-piston-friction": (
        "n2_friction_n", "resonator_seal_n", RESONATOR_FRICTION_VELOCITY_M_S,
    ),
    "weld-friction-hysteresis": ("weld_lag_s",),
    "sensor-gain": ("position_gain",),
    "sensor-offset": ("position_offset_m", "resonator_x1_offset_m", "resonator_x2_offset_m"),
    "pressure-sensor-lag": ("pressure_sensor_tau_s",),
    "structural-compliance": ("compliance_m_n", "compliance_damping", None, None),
}  # fmt: skip


def sheet_values(machine: Machine) -> dict[str, float]:
    """The ep entries of the physics terms the sheet switches on (lfwbatch.sim.terms), from
    the terms' own vector blocks (:data:`TERM_ENTRIES`), so that the plant honours the sheet
    like the model does. What the plant cannot represent is refused, naming the entry: a
    shape the plant holds fixed set otherwise, a term it does not have, or flow-force land
    coefficients that differ (the plant has one)."""
    from lfwbatch.sim.terms import TERMS
    from lfwbatch.sim.value import model_from_machine

    model = model_from_machine(machine)  # an unknown [terms.ID] is refused here too
    out: dict[str, float] = {}
    for term_id in model.terms:
        block = TERMS[term_id].block(model.value)
        if term_id == "flow-force":
            out["flow_force_n_pa"] = _one_flow_force(machine, block)
            continue
        entries = TERM_ENTRIES.get(term_id)
        if entries is None:
            if any(v != 0.0 for v in block):
                raise LfwError(
                    f"machine sheet {machine.source}: the synthetic plant has no "
                    f"{term_id!r} physics; set its values to 0 or leave [terms.{term_id}] out"
                )
            continue
        names = [prm.name for prm in TERMS[term_id].params]
        for i, (entry, v) in enumerate(zip(entries, block, strict=True)):
            if isinstance(entry, str):
                out[entry] = float(v)
            elif entry is not None and v != entry:
                raise LfwError(
                    f"machine sheet {machine.source}: terms.{term_id}.{names[i]} = {v:g}, but "
                    f"the synthetic plant holds it at {entry:g}; use that value"
                )
    return out


def _one_flow_force(machine: Machine, block: tuple[float, ...]) -> float:
    """The plant's one flow-force coefficient from the term's four land coefficients."""
    k = set(block)
    if len(k) > 1:
        raise LfwError(
            f"machine sheet {machine.source}: the synthetic plant has one flow-force "
            "coefficient; give fourth_stage.flow_force_per_land_1 and _2 one value for "
            "both valves"
        )
    return k.pop()


#: Entries that several sources (machine spread, effects, faults, wear) add up; the others
#: are set by the last source.
ADDITIVE = frozenset(
    {"lap_a", "lap_b", "flow_gain_a", "flow_gain_b", "position_gain", "position_offset_m"}
)


def merge(values: dict[str, float], more: Mapping[str, float]) -> dict[str, float]:
    """Merge ``more`` into ``values`` in place (:data:`ADDITIVE` entries add up); returns it."""
    for key, value in more.items():
        values[key] = values.get(key, 0.0) + value if key in ADDITIVE else value
    return values


def with_values(ep: np.ndarray, values: Mapping[str, float]) -> np.ndarray:
    """A copy of ``ep`` with entries replaced by name; an unknown name is an error."""
    out = ep.copy()
    for name, value in values.items():
        if name not in EP_IDX:
            raise LfwError(f"unknown plant parameter {name!r}; valid: {', '.join(EP_NAMES)}")
        out[EP_IDX[name]] = float(value)
    return out


@dataclass(frozen=True)
class Effect:
    """A plant effect: ``defaults`` are the ep entries at magnitude 1 (``scaled`` ones are
    multiplied by the magnitude, ``fixed`` ones are shape parameters set as given)."""

    name: str
    summary: str
    physics: str
    scaled: Mapping[str, float]
    footprint: str
    fixed: Mapping[str, float] = field(default_factory=dict)

    def values(self, magnitude: float = 1.0) -> dict[str, float]:
        """The ep entries of this effect at ``magnitude``."""
        return {**self.fixed, **{k: v * magnitude for k, v in self.scaled.items()}}


EFFECTS: dict[str, Effect] = {
    e.name: e
    for e in (
        Effect(
            "compliance",
            "structural compliance between actuator rod and inner cage (a 1.1 kHz mode)",
            "thesis 4.2.5.3 takes the rods as rigid; a spring-damper joins the actuator rod "
            "(stroke_m, load cell) to the inner cage (position_m, accelerometer, resonator, weld)",
            {"compliance_m_n": 2.5e-10},
            "stroke_minus_position",
            {"compliance_damping": 0.05},
        ),
        Effect(
            "seal-friction",
            "Coulomb and viscous friction of the actuator piston seals",
            "Table 5 gives zero Coulomb friction; the seals add F_c*tanh(v/v_c) + b*v on the piston",
            {"seal_coulomb_n": 4.5e3, "seal_viscous_n_s_m": 3.0e3},
            "force_balance",
        ),
        Effect(
            "valve-viscous",
            "viscous friction of the 3rd and 4th-stage valve spools",
            "thesis 4.2.3 footnote 3 ignores spool viscous friction; b*v opposes each spool",
            {"spool3_viscous_n_s_m": 60.0, "spool4_viscous_n_s_m": 3.0e3},
            "valve_a_spool_m",
        ),
        Effect(
            "spool-lap",
            "4th-stage spool overlap (a dead band at null) on both valves",
            "Table 4 gives 0 % overlap; each metering land opens only beyond the lap",
            {"lap_a": 0.0015, "lap_b": 0.0015},
            "valve_a_spool_m",
        ),
        Effect(
            "valve-hysteresis",
            "hysteresis of the servo valves (a play on the valve input)",
            "Table 4 gives 0 % hysteresis; the valve input follows the servo drive through a play",
            {"hysteresis_a": 0.002, "hysteresis_b": 0.002},
            "position_m",
        ),
        Effect(
            "flow-force",
            "steady axial flow forces on the 4th-stage spools",
            "Table 4 gives zero flow force; F = -k * opening * (land pressure drops) closes the spool",
            {"flow_force_n_pa": 4.0e-4},
            "valve_a_spool_m",
        ),
        Effect(
            "cross-port-bleed",
            "cross-port bleed orifice across the actuator piston",
            "Table 5 gives zero bleed; q = c*sqrt(P1-P2) flows from C1 to C2",
            {"bleed_m3_s_pa05": 4.0e-7},
            "valve_a_spool_m",
        ),
        Effect(
            "supply-drop",
            "supply pressure drop under flow in the supply line",
            "thesis 4.2.3 takes P_s constant; the manifold loses k*Q^2 of the actuator flow "
            "through a 2 ms lag (accumulator and line)",
            {"supply_drop_pa_s2_m6": 6.0e8},
            "actuator_p1_pa",
        ),
        Effect(
            "resonator-friction",
            "friction of the nitrogen pistons and the main resonator piston in their bores",
            "thesis 4.2.5.2 leaves it out; Coulomb friction on each nitrogen piston and on the "
            "main resonator piston (an extra load on the cage)",
            {"n2_friction_n": 800.0, "resonator_seal_n": 1.0e3},
            "force_n",
        ),
        Effect(
            "weld-hysteresis",
            "hysteresis of the weld friction characteristic (frictional memory)",
            "Appendix 1 draws mu(v) through the origin though the data show hysteresis; mu "
            "follows the velocity through a first-order lag",
            {"weld_lag_s": 2.5e-4},
            "force_n",
        ),
        Effect(
            "resonator-offset",
            "constant offsets of the nitrogen-piston position transducers",
            "Appendix 4: a constant shift on the resonator C1/C2 position signals",
            {"resonator_x1_offset_m": 1.2e-4, "resonator_x2_offset_m": -0.8e-4},
            "resonator_x1_m",
        ),
        Effect(
            "pressure-sensor-lag",
            "first-order dynamics of the pressure transducers",
            "the model reads pressures directly; each transducer lags by a time constant",
            {"pressure_sensor_tau_s": 2.5e-4},
            "resonator_load_n",
        ),
    )
}


def effect(name: str) -> Effect:
    """The effect named ``name``; a miss names the valid choices."""
    try:
        return EFFECTS[name]
    except KeyError:
        raise LfwError(f"unknown plant effect {name!r}; valid: {', '.join(EFFECTS)}") from None
