"""Machine parameter sheet: load, validate and hold the LF60 parameters as frozen objects.

A sheet (TOML) has the sections of ``lfwbatch/machine/lf60.toml``. Every entry is a table
``{value, unit, source, [note], [value_si, unit_si]}``: where ``value_si`` is present it is the
SI value, otherwise ``value`` is already SI in ``unit`` (the rule of the sheet's header).
Components (weld recipes) are plain tables under ``[components.NAME]``.

A valve-stage section (:data:`VALVE_SECTIONS`) may carry sub-tables ``[SECTION.valve_a]``
and ``[SECTION.valve_b]`` whose entries override the section's for that valve (named
``fourth_stage.valve_b.flow_constant``; :meth:`Machine.stage` gives a valve's effective
section). ``[terms.ID]`` tables name the physics terms a model adds to the thesis's, with
their own parameters as entries (checked against the term registry by
:func:`lfwbatch.sim.value.load_model`, where the terms live).

Validation is strict: an unknown or missing section or key, a unit outside
:data:`KNOWN_UNITS`, or a non-physical value is a :class:`~lfwbatch.errors.MachineSheetError`
that names the key. So is an entry the model cannot honour (:data:`FIXED_ENTRIES`, a
3rd-stage overlap): no entry is silently ignored. Models with other values are written
back in the same format (:func:`lfwbatch.machine.writer.sheet_text`), so a user can diff
them with the original.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import hashlib
import json
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from lfwbatch.channels import WELD_KINDS
from lfwbatch.errors import MachineSheetError

DEFAULT_SHEET = "lf60.toml"

#: Units a sheet entry may quote (as ``unit`` or ``unit_si``).
KNOWN_UNITS: frozenset[str] = frozenset(
    {
        "%", "(l/min)^2", "1", "1/mm", "1/m", "1/s", "1/sample", "GPa", "Hz", "N s/m", "N",
        "N/m", "N/Pa", "Pa", "US gal/min", "bar", "bit", "cm^2", "cm^3", "dB", "deg", "rad", "degC",
        "kN per bar", "kg", "l", "l/min at 70 bar", "l/min", "l/min/bar", "m", "m/s", "m/s^2",
        "m^2", "m^3", "m^3/s", "m^3/s/Pa", "m^3/s/Pa^0.5", "mm", "ms", "period", "rad/s", "s",
        "s/m", "sample", "m/N",
    }
)  # fmt: skip

#: Units an entry may quote for its ``value`` only beside ``value_si`` (once it is not
#: zero): per unit, its SI unit (``unit_si``) and the SI value of one of it. Where an entry
#: gives both, they must agree (to 0.1 %: the sheet rounds): a ``value`` edited without its
#: ``value_si`` is refused rather than silently ignored.
NON_SI_UNITS: dict[str, tuple[str, float]] = {
    "kN per bar": ("N/Pa", 0.01), "GPa": ("Pa", 1e9), "bar": ("Pa", 1e5), "mm": ("m", 1e-3),
    "1/mm": ("1/m", 1e3), "ms": ("s", 1e-3), "cm^2": ("m^2", 1e-4), "cm^3": ("m^3", 1e-6),
    "l": ("m^3", 1e-3), "l/min": ("m^3/s", 1.0 / 60e3), "l/min/bar": ("m^3/s/Pa", 1.0 / 6e9),
    "US gal/min": ("m^3/s", 3.785411784e-3 / 60.0), "deg": ("rad", math.pi / 180.0),
}  # fmt: skip
#: Units that need ``value_si`` too but convert by no one factor (the controller's sample
#: time, a leakage quoted as a flow at a reference pressure): not checked against it.
NON_SI_BY_MACHINE: frozenset[str] = frozenset(
    {"1/sample", "sample", "l/min at 70 bar", "(l/min)^2"}
)
#: An SI unit quoted beside another SI unit of its quantity: the factor between them.
SI_CONVERSIONS: dict[tuple[str, str], float] = {("Hz", "rad/s"): 2.0 * math.pi}

#: Keys (``section.key``) whose value may be zero; every other numeric value must be > 0.
ZERO_ALLOWED: frozenset[str] = frozenset(
    {
        "supply.supply_pressure_drop", "supply.return_pressure", "controller.apc_freeze_fraction",
        "controller.apc_regularisation", "controller.fourth_stage_ki", "controller.fourth_stage_kd",
        "controller.load_command", "controller.outer_ki", "controller.outer_kd",
        "controller.load_ki", "third_stage.overlap", "third_stage.hysteresis",
        "third_stage.viscous_friction", "third_stage.leakage", "third_stage.end_stop_damping",
        "fourth_stage.flow_force_per_land_1", "fourth_stage.flow_force_per_land_2",
        "fourth_stage.overlap", "fourth_stage.viscous_friction", "fourth_stage.leakage",
        "fourth_stage.end_stop_damping", "actuator.cross_piston_leakage",
        "actuator.cross_port_bleed", "actuator.coulomb_friction", "actuator.buffer_damping",
        "actuator.rod_mass_beyond_load_cell", "resonator.cross_piston_leakage",
        "mechanics.friction_constant", "forge.ripple", "sensors.mass_compensation",
        "thermal.valve_temperature_rise", "pilot.delay", "actuator.starting_pressure",
        "third_stage.starting_pressure", "fourth_stage.starting_pressure",
    }
    | {f"sensors.noise_{n}" for n in (
        "position", "stroke", "load_cell", "acceleration", "actuator_pressure",
        "resonator_pressure", "resonator_position", "spool", "forge_force", "upset",
        "supply_pressure", "temperature")}
)  # fmt: skip

#: Keys whose value may be negative (phases, slopes, decibels, lap: negative = underlap).
NEGATIVE_ALLOWED: frozenset[str] = frozenset(
    {
        "controller.apc_phase", "controller.load_command", "weld.falling_slope",
        "third_stage.amplitude_ratio_at_lag90", "third_stage.overlap", "fourth_stage.overlap",
    }
)  # fmt: skip


#: Sections describing one servo valve's stages (per-valve sub-tables allowed).
VALVE_SECTIONS: tuple[str, ...] = ("pilot", "third_stage", "fourth_stage")
VALVES: tuple[str, ...] = ("valve_a", "valve_b")
#: Valve-section keys that describe the pair of valves, not one (no per-valve override).
NOT_PER_VALVE: frozenset[str] = frozenset({"fourth_stage.number_of_valves"})

#: Entries the model supports only at one value (SI), with the reason; another value is an
#: error naming the key (the model would otherwise ignore it).
FIXED_ENTRIES: dict[str, tuple[float, str]] = {
    "controller.apc_quadrature": (
        0.25,
        "the APC's second regressor is the quarter-period delay of eq. (5) by construction",
    ),
    "controller.fourth_stage_ki": (0.0, "the analog 4th-stage loop is proportional (Table 4)"),
    "controller.fourth_stage_kd": (0.0, "the analog 4th-stage loop is proportional (Table 4)"),
    "fourth_stage.number_of_valves": (2.0, "the model has valves A and B (thesis 4.2.3)"),
    "third_stage.overlap": (
        0.0,
        "the model has no 3rd-stage lap; a 4th-stage lap is fourth_stage.overlap (term spool-lap)",
    ),
}


@dataclass(frozen=True)
class Supply:
    """[supply] of the machine sheet, SI values."""

    supply_pressure: float  # [Pa]
    return_pressure: float  # [Pa]
    supply_pressure_drop: float  # [Pa]


@dataclass(frozen=True)
class Fluid:
    """[fluid] of the machine sheet, SI values."""

    bulk_modulus: float  # [Pa]
    orifice_regularisation_pressure: float  # [Pa]
    atmospheric_pressure: float  # [Pa]
    cavitation_pressure_abs: float  # [Pa]


@dataclass(frozen=True)
class Controller:
    """[controller] of the machine sheet, SI values."""

    sample_rate: float  # [Hz]
    apc_gain: float  # [1]
    apc_phase: float  # [rad]
    apc_adaptation_rate: float  # [1/s]
    apc_freeze_fraction: float  # [1]
    apc_regularisation: float  # [m^2]
    apc_quadrature: float  # [period]
    outer_kp: float  # [1]
    outer_ki: float  # [1/s]
    outer_kd: float  # [s]
    position_error_full_scale: float  # [m]
    integrator_limit: float  # [1]
    drive_limit: float  # [1]
    fourth_stage_kp: float  # [1/m]
    fourth_stage_ki: float  # [1]
    fourth_stage_kd: float  # [1]
    third_stage_kp: float  # [1]
    load_kp: float  # [1]
    load_ki: float  # [1/s]
    load_command: float  # [N]


@dataclass(frozen=True)
class Pilot:
    """[pilot] of the machine sheet, SI values."""

    rated_flow: float  # [m^3/s]
    rated_pressure_drop_per_land: float  # [Pa]
    flow_constant: float  # [m^3/s/Pa^0.5]
    natural_frequency: float  # [rad/s]
    damping_ratio: float  # [1]
    delay: float  # [s]


@dataclass(frozen=True)
class ThirdStage:
    """[third_stage] of the machine sheet, SI values."""

    rated_flow: float  # [m^3/s]
    rated_pressure_drop_per_land: float  # [Pa]
    flow_constant: float  # [m^3/s/Pa^0.5]
    lag90_frequency: float  # [Hz]
    amplitude_ratio_at_lag90: float  # [dB]
    overlap: float  # [%]
    hysteresis: float  # [%]
    slew_time_full_step: float  # [s]
    body_saturation_flow: float  # [m^3/s]
    spool_area: float  # [m^2]
    half_stroke: float  # [m]
    spool_mass: float  # [kg]
    end_volume: float  # [m^3]
    leakage: float  # [m^3/s/Pa]
    viscous_friction: float  # [N s/m]
    end_stop_stiffness: float  # [N/m]
    end_stop_damping: float  # [N s/m]
    starting_pressure: float  # [Pa]


@dataclass(frozen=True)
class FourthStage:
    """[fourth_stage] of the machine sheet, SI values."""

    number_of_valves: float  # [1]
    spool_area: float  # [m^2]
    half_stroke: float  # [m]
    end_volume: float  # [m^3]
    spool_mass: float  # [kg]
    leakage: float  # [m^3/s/Pa]
    starting_pressure: float  # [Pa]
    rated_flow: float  # [m^3/s]
    rated_pressure_drop: float  # [Pa]
    flow_constant: float  # [m^3/s/Pa^0.5]
    flow_force_per_land_1: float  # [kN per bar]
    flow_force_per_land_2: float  # [kN per bar]
    overlap: float  # [%]
    viscous_friction: float  # [N s/m]
    end_stop_stiffness: float  # [N/m]
    end_stop_damping: float  # [N s/m]
    lvdt_gain: float  # [1]


@dataclass(frozen=True)
class Actuator:
    """[actuator] of the machine sheet, SI values."""

    piston_area: float  # [m^2]
    working_stroke: float  # [m]
    buffer_length: float  # [m]
    buffer_force_constant: float  # [1]
    buffer_stiffness: float  # [N/m]
    buffer_damping: float  # [N s/m]
    oil_volume_total: float  # [m^3]
    piston_mass: float  # [kg]
    cross_piston_leakage: float  # [m^3/s/Pa]
    cross_port_bleed: float  # [m^3/s/Pa^0.5]
    coulomb_friction: float  # [N]
    starting_pressure: float  # [Pa]
    rod_mass_beyond_load_cell: float  # [kg]


@dataclass(frozen=True)
class Resonator:
    """[resonator] of the machine sheet, SI values."""

    piston_area: float  # [m^2]
    nitrogen_piston_diameter: float  # [m]
    nitrogen_piston_area: float  # [m^2]
    cross_piston_leakage: float  # [m^3/s/Pa]
    piston_mass: float  # [kg]
    nitrogen_piston_mass: float  # [kg]
    oil_volume: float  # [m^3]
    nitrogen_volume: float  # [m^3]
    polytropic_index: float  # [1]
    precharge_pressure: float  # [Pa]


@dataclass(frozen=True)
class Mechanics:
    """[mechanics] of the machine sheet, SI values."""

    inner_cage_tooling_mass: float  # [kg]
    friction_constant: float  # [N]
    friction_velocity_scale: float  # [m/s]


@dataclass(frozen=True)
class Weld:
    """[weld] of the machine sheet, SI values."""

    v0: float  # [m/s]
    mu_max: float  # [1]
    v1_amplitude_slope: float  # [m/s]
    falling_slope: float  # [s/m]
    mu_floor: float  # [1]
    amplitude_tracker_threshold: float  # [m]


@dataclass(frozen=True)
class Forge:
    """[forge] of the machine sheet, SI values."""

    response_time_constant: float  # [s]
    ripple: float  # [1]


@dataclass(frozen=True)
class Sensors:
    """[sensors] of the machine sheet, SI values."""

    record_rate: float  # [Hz]
    mass_compensation: float  # [kg]
    quantisation_bits: float  # [bit]
    noise_position: float  # [m]
    full_scale_position: float  # [m]
    noise_stroke: float  # [m]
    full_scale_stroke: float  # [m]
    noise_load_cell: float  # [N]
    full_scale_force: float  # [N]
    noise_acceleration: float  # [m/s^2]
    full_scale_acceleration: float  # [m/s^2]
    noise_actuator_pressure: float  # [Pa]
    full_scale_pressure: float  # [Pa]
    noise_resonator_pressure: float  # [Pa]
    noise_resonator_position: float  # [m]
    full_scale_resonator_position: float  # [m]
    noise_spool: float  # [m]
    full_scale_spool: float  # [m]
    noise_forge_force: float  # [N]
    noise_upset: float  # [m]
    full_scale_upset: float  # [m]
    noise_supply_pressure: float  # [Pa]
    noise_temperature: float  # [degC]


@dataclass(frozen=True)
class Thermal:
    """[thermal] of the machine sheet, SI values."""

    valve_temperature: float  # [degC]
    valve_temperature_rise: float  # [degC]


@dataclass(frozen=True)
class Component:
    """A weld recipe under ``[components.NAME]`` (SI units, names carry them)."""

    name: str
    weld_kind: str
    weld_area_m2: float
    frequency_hz: float
    amplitude_m: float
    friction_force_n: float
    forge_force_n: float
    seating_force_n: float
    contact_s: float
    ramp_up_s: float
    conditioning_s: float
    burnoff_s: float
    ramp_down_s: float
    forging_s: float
    burnoff_m: float
    forge_upset_m: float
    resonator_precharge_pa: float
    source: str


SECTIONS: dict[str, type] = {
    "supply": Supply,
    "fluid": Fluid,
    "controller": Controller,
    "pilot": Pilot,
    "third_stage": ThirdStage,
    "fourth_stage": FourthStage,
    "actuator": Actuator,
    "resonator": Resonator,
    "mechanics": Mechanics,
    "weld": Weld,
    "forge": Forge,
    "sensors": Sensors,
    "thermal": Thermal,
}


@dataclass(frozen=True)
class Machine:
    """A validated machine sheet: one frozen object per section, plus the components.

    ``raw`` keeps the parsed TOML so that calibrated sheets are written in the same format;
    ``sha256`` identifies the sheet's content (used by limits databases and result caches).
    """

    supply: Supply
    fluid: Fluid
    controller: Controller
    pilot: Pilot
    third_stage: ThirdStage
    fourth_stage: FourthStage
    actuator: Actuator
    resonator: Resonator
    mechanics: Mechanics
    weld: Weld
    forge: Forge
    sensors: Sensors
    thermal: Thermal
    components: dict[str, Component]
    raw: dict[str, Any] = dataclasses.field(repr=False, compare=False)
    source: str = "lf60.toml"
    #: {section: {valve: {key: SI value}}}, the per-valve sub-tables.
    valve_overrides: dict[str, dict[str, dict[str, float]]] = dataclasses.field(
        default_factory=dict, repr=False
    )
    #: {term id: {key: SI value}}, the ``[terms.ID]`` tables (checked by the model).
    terms: dict[str, dict[str, float]] = dataclasses.field(default_factory=dict, repr=False)
    #: The sheet's text as read (comments and layout), for writing edited copies.
    text: str = dataclasses.field(default="", repr=False, compare=False)

    @property
    def sha256(self) -> str:
        """Hash of the sheet's numeric content (key order and comments do not matter)."""
        blob = json.dumps(_numeric_content(self.raw), sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()

    def stage(self, section: str, valve: str) -> Any:
        """Valve ``valve``'s (``valve_a``/``valve_b``) effective ``section`` (one of
        :data:`VALVE_SECTIONS`): the section's values with that valve's overrides, e.g.
        ``machine.stage("fourth_stage", "valve_b").flow_constant`` [m^3/s/Pa^0.5]."""
        if section not in VALVE_SECTIONS or valve not in VALVES:
            raise MachineSheetError(
                f"no valve stage {section}.{valve}: sections {', '.join(VALVE_SECTIONS)}, "
                f"valves {', '.join(VALVES)}"
            )
        base = getattr(self, section)
        changes = self.valve_overrides.get(section, {}).get(valve, {})
        return dataclasses.replace(base, **changes) if changes else base

    def component(self, name: str) -> Component:
        """The recipe named ``name``; a miss names the valid choices."""
        try:
            return self.components[name]
        except KeyError:
            raise MachineSheetError(
                f"unknown component {name!r} in machine sheet {self.source}; "
                f"valid: {', '.join(sorted(self.components))}"
            ) from None

    def with_values(self, values: dict[str, float], note: str = "") -> Machine:
        """A copy with SI values replaced, keyed ``section.key`` (for calibration studies),
        or ``components.NAME.key`` for a number of a component's recipe (SI, as stored).

        A replaced entry keeps its unit text; its ``value_si`` (or ``value`` where the unit is
        SI) takes the new number and ``source`` records ``note`` (a component's ``source``
        is left as it is: it describes the recipe).
        """
        raw = copy.deepcopy(self.raw)
        for dotted, si in values.items():
            if dotted.startswith("components."):
                _set_component_number(raw, dotted, float(si))
                continue
            set_entry(raw, dotted, float(si), note)
        return parse_sheet(raw, source=self.source, text=self.text)


def _set_component_number(raw: dict[str, Any], name: str, si: float) -> None:
    """Set ``components.COMPONENT.field`` (a number of a component's recipe, SI) in place."""
    component, _, field = name.removeprefix("components.").rpartition(".")
    table = raw.get("components", {}).get(component)
    if not isinstance(table, dict) or isinstance(table.get(field, ""), str):
        raise MachineSheetError(f"cannot set {name!r}: no such number in the sheet's components")
    table[field] = si


def set_entry(raw: dict[str, Any], name: str, si: float, note: str = "", unit: str = "1") -> None:
    """Set the SI value of entry ``name`` (``section.key``, ``section.valve_b.key``,
    ``terms.ID.key``) in a parsed sheet, in place. An existing entry keeps its units: its
    ``value_si`` takes ``si`` and its ``value`` (in the quoted unit) is scaled alike where it
    can be, else it becomes SI; an entry without ``value_si`` in a unit of
    :data:`NON_SI_UNITS` gets ``value_si`` and ``unit_si``, its ``value`` in its own unit.
    A missing per-valve or term entry is created from the
    section's (its unit) or in SI ``unit``; any other unknown name is an error."""
    parts = name.split(".")
    table = raw
    for part in parts[:-1]:
        nxt = table.get(part)
        if nxt is None and (part in VALVES or parts[0] == "terms"):
            nxt = table[part] = {}
        if not isinstance(nxt, dict) or "value" in nxt:
            raise MachineSheetError(f"cannot set {name!r}: no such entry in the sheet")
        table = nxt
    key = parts[-1]
    entry = table.get(key)
    if entry is None and len(parts) == 3 and parts[1] in VALVES:
        base = raw.get(parts[0], {}).get(key)
        if isinstance(base, dict):
            entry = table[key] = {
                k: v for k, v in base.items() if k in ("value", "unit", "value_si", "unit_si")
            }
            entry["source"] = f"per-valve value of {parts[0]}.{key}"
    if entry is None and parts[0] == "terms" and len(parts) == 3:
        entry = table[key] = {"value": si, "unit": unit, "source": note or "set by the model"}
    if not isinstance(entry, dict) or "value" not in entry:
        raise MachineSheetError(f"cannot set {name!r}: no such entry in the sheet")
    if "value_si" in entry:
        old_si, old = entry["value_si"], entry["value"]
        if old_si != 0 and isinstance(old, int | float) and not isinstance(old, bool):
            entry["value"] = float(old) * (si / float(old_si))
            entry["value_si"] = si
        else:
            entry["value"] = si
            entry["unit"] = entry.get("unit_si", entry["unit"])
            entry.pop("unit_si", None)
            entry.pop("value_si", None)
    elif entry.get("unit") in NON_SI_UNITS and si != 0:
        unit_si, one = NON_SI_UNITS[entry["unit"]]
        entry["value"], entry["value_si"], entry["unit_si"] = si / one, si, unit_si
    else:
        entry["value"] = si
    if note:
        entry["source"] = note


def _numeric_content(raw: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, section in raw.items():
        if name == "meta":
            continue
        if name == "components":
            out[name] = {
                c: {k: v for k, v in rec.items() if k not in ("source", "ci95")}
                for c, rec in section.items()
            }
            continue
        out[name] = _table_values(section)
    return out


def _table_values(table: dict[str, Any]) -> dict[str, Any]:
    """SI values of a table's entries, sub-tables (per-valve, terms) nested."""
    out: dict[str, Any] = {}
    for k, e in table.items():
        if isinstance(e, dict):
            out[k] = _si_value(e) if "value" in e else _table_values(e)
    return out


def _si_value(entry: dict[str, Any]) -> float:
    return float(entry["value_si"] if "value_si" in entry else entry["value"])


def entry_problem(rule: str, where: str, value: float) -> str | None:
    """What is wrong with SI ``value`` for entry ``where`` whose sign rules are those of
    ``rule`` (``section.key``; :data:`ZERO_ALLOWED`, :data:`NEGATIVE_ALLOWED`,
    :data:`FIXED_ENTRIES`), or None."""
    if not math.isfinite(value):
        return f"{where}: value must be finite, got {value}"
    if value < 0 and rule not in NEGATIVE_ALLOWED:
        return f"{where}: negative value {value} is not physical; it must be >= 0"
    if value == 0 and rule not in ZERO_ALLOWED and rule not in NEGATIVE_ALLOWED:
        return f"{where}: zero is not physical here; it must be > 0"
    if rule in FIXED_ENTRIES and value != FIXED_ENTRIES[rule][0]:
        fixed, why = FIXED_ENTRIES[rule]
        return f"{where}: the model supports only {fixed:g} here ({why}); got {value:g}"
    return None


def _entry_value(
    section: str,
    key: str,
    entry: Any,
    problems: list[str],
    where: str | None = None,
    signs: bool = True,
) -> float:
    rule = f"{section}.{key}"
    where = where or rule
    if not isinstance(entry, dict) or "value" not in entry or "unit" not in entry:
        problems.append(f"{where}: expected a table with 'value' and 'unit'")
        return math.nan
    for unit_key in ("unit", "unit_si"):
        unit = entry.get(unit_key)
        if unit is not None and unit not in KNOWN_UNITS:
            problems.append(
                f"{where}: unknown {unit_key} {unit!r}; known units: {', '.join(sorted(KNOWN_UNITS))}"
            )
    raw_value = entry["value_si"] if "value_si" in entry else entry["value"]
    if isinstance(raw_value, bool) or not isinstance(raw_value, int | float):
        problems.append(f"{where}: value must be a number, got {raw_value!r}")
        return math.nan
    if "ci95" in entry:
        _check_interval(f"{where}.ci95", entry["ci95"], problems)
    value = float(raw_value)
    if signs:
        problem = entry_problem(rule, where, value)
    else:
        problem = None if math.isfinite(value) else f"{where}: value must be finite, got {value}"
    if problem is None:
        problem = _units_problem(where, entry, value)
    if problem:
        problems.append(problem)
    return value


def _units_problem(where: str, entry: dict[str, Any], value_si: float) -> str | None:
    """An entry whose ``value`` is in a non-SI unit without ``value_si`` (it would be read as
    SI), or whose ``value`` and ``value_si`` disagree (one edited without the other)."""
    unit, unit_si = entry["unit"], entry.get("unit_si")
    if "value_si" not in entry:
        if value_si == 0 or (unit not in NON_SI_UNITS and unit not in NON_SI_BY_MACHINE):
            return None
        hint = ""
        if unit in NON_SI_UNITS:
            si_unit, one = NON_SI_UNITS[unit]
            hint = f' with unit_si = "{si_unit}" (1 {unit} = {one:g} {si_unit})'
        return (
            f"{where}: {unit} is not an SI unit, so the value must come with its SI value: "
            f"give it as value_si{hint}, or quote value in SI"
        )
    factor = SI_CONVERSIONS.get((unit, unit_si))
    if unit in NON_SI_UNITS and NON_SI_UNITS[unit][0] == unit_si:
        factor = NON_SI_UNITS[unit][1]
    value = entry["value"]
    if factor is None or isinstance(value, bool) or not isinstance(value, int | float):
        return None
    if math.isclose(value * factor, value_si, rel_tol=1e-3, abs_tol=1e-300):
        return None
    return (
        f"{where}: value {value:g} {unit} is {value * factor:g} {unit_si}, but value_si is "
        f"{value_si:g} {unit_si}: the two disagree (one was edited without the other); "
        "change both, or give only value in SI"
    )


def _parse_section(section: str, cls: type, table: Any, problems: list[str]) -> Any:
    if not isinstance(table, dict):
        problems.append(f"[{section}]: expected a table")
        return None
    names = [f.name for f in dataclasses.fields(cls)]
    sub = VALVES if section in VALVE_SECTIONS else ()
    for key in table:
        if key not in names and key not in sub:
            extra = f" (and per-valve tables {', '.join(sub)})" if sub else ""
            problems.append(f"{section}.{key}: unknown key; valid keys: {', '.join(names)}{extra}")
    values = {}
    for key in names:
        if key not in table:
            problems.append(f"{section}.{key}: missing key{_packaged_hint(section, key)}")
            values[key] = math.nan
        else:
            values[key] = _entry_value(section, key, table[key], problems)
    return cls(**values)


def _packaged_text() -> str:
    """The packaged LF60 sheet's TOML text."""
    return resources.files("lfwbatch.machine").joinpath(DEFAULT_SHEET).read_text("utf-8")


@functools.cache
def _packaged_sections() -> dict[str, Any]:
    """The packaged LF60 sheet's tables (parsed once)."""
    return tomllib.loads(_packaged_text())


def _packaged_hint(section: str, key: str) -> str:
    """What to do about a missing ``section.key``: add it, as the packaged sheet has it."""
    entry = _packaged_sections().get(section, {}).get(key)
    if not isinstance(entry, dict) or "value" not in entry:
        return f"; add it to [{section}] (see {DEFAULT_SHEET}, the packaged sheet)"
    fields = ", ".join(
        f"{name} = {json.dumps(entry[name])}"
        for name in ("value", "unit", "value_si", "unit_si")
        if name in entry
    )
    return (
        f"; add it to [{section}], for example as the packaged {DEFAULT_SHEET} has it: "
        f'{key} = {{ {fields}, source = "..." }}'
    )


def _parse_valve_overrides(
    section: str, table: dict[str, Any], names: list[str], problems: list[str]
) -> dict[str, dict[str, float]]:
    """The ``[SECTION.valve_a]`` / ``[SECTION.valve_b]`` sub-tables of a valve section."""
    out: dict[str, dict[str, float]] = {}
    allowed = [n for n in names if f"{section}.{n}" not in NOT_PER_VALVE]
    for valve in VALVES:
        sub = table.get(valve)
        if sub is None:
            continue
        where = f"{section}.{valve}"
        if not isinstance(sub, dict) or "value" in sub:
            problems.append(f"[{where}]: expected a table of entries")
            continue
        values = {}
        for key, entry in sub.items():
            if key not in allowed:
                problems.append(
                    f"{where}.{key}: unknown per-valve key; valid keys: {', '.join(allowed)}"
                )
                continue
            values[key] = _entry_value(section, key, entry, problems, where=f"{where}.{key}")
        out[valve] = values
    return out


def _parse_terms(table: Any, problems: list[str]) -> dict[str, dict[str, float]]:
    """The ``[terms.ID]`` tables: {id: {key: SI value}} (ids and keys checked by the model)."""
    if not isinstance(table, dict):
        problems.append("[terms]: expected [terms.ID] tables")
        return {}
    out: dict[str, dict[str, float]] = {}
    for term_id, entries in table.items():
        if not isinstance(entries, dict) or "value" in entries:
            problems.append(f"[terms.{term_id}]: expected a table of entries")
            continue
        out[term_id] = {
            key: _entry_value("terms", key, e, problems, f"terms.{term_id}.{key}", signs=False)
            for key, e in entries.items()
        }
    return out


def _check_interval(where: str, value: Any, problems: list[str]) -> None:
    """A calibrated value's ``ci95 = [low, high]`` (entry's own unit): two finite numbers."""
    ok = (
        isinstance(value, list)
        and len(value) == 2
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
        and all(math.isfinite(float(v)) for v in value)
        and float(value[0]) <= float(value[1])
    )
    if not ok:
        problems.append(f"{where}: expected [low, high], two finite numbers, low <= high")


def _parse_component(name: str, table: Any, problems: list[str]) -> Component | None:
    where = f"components.{name}"
    if not isinstance(table, dict):
        problems.append(f"[{where}]: expected a table")
        return None
    names = [f.name for f in dataclasses.fields(Component) if f.name != "name"]
    intervals = table.get("ci95", {})
    if not isinstance(intervals, dict):
        problems.append(f"{where}.ci95: expected a table {{key = [low, high]}}")
        intervals = {}
    for key, value in intervals.items():
        if key not in names or key in ("weld_kind", "source"):
            problems.append(f"{where}.ci95.{key}: not a number of the recipe")
        else:
            _check_interval(f"{where}.ci95.{key}", value, problems)
    for key in table:
        if key not in names and key != "ci95":
            problems.append(f"{where}.{key}: unknown key; valid keys: {', '.join(names)}, ci95")
    values: dict[str, Any] = {"name": name}
    for key in names:
        if key not in table:
            problems.append(f"{where}.{key}: missing key")
            values[key] = "" if key in ("weld_kind", "source") else math.nan
            continue
        v = table[key]
        if key in ("weld_kind", "source"):
            if not isinstance(v, str):
                problems.append(f"{where}.{key}: expected a string, got {v!r}")
            elif key == "weld_kind" and v not in WELD_KINDS:
                problems.append(f"{where}.weld_kind: {v!r} is not one of {', '.join(WELD_KINDS)}")
            values[key] = v
        elif isinstance(v, bool) or not isinstance(v, int | float) or not float(v) > 0:
            problems.append(f"{where}.{key}: must be a positive number, got {v!r}")
            values[key] = math.nan
        else:
            values[key] = float(v)
    return Component(**values)


def parse_sheet(raw: dict[str, Any], source: str = "<sheet>", text: str = "") -> Machine:
    """Validate a parsed sheet and build the :class:`Machine`; all problems in one error.
    ``text`` is the sheet's text where it was read from one (kept for edited copies)."""
    problems: list[str] = []
    allowed = set(SECTIONS) | {
        "meta",
        "components",
        "terms",
        "prediction",
    }  # prediction: lfwbatch.predict.sheet
    for name in raw:
        if name not in allowed:
            problems.append(f"[{name}]: unknown section; valid: {', '.join(sorted(allowed))}")
    sections = {}
    overrides: dict[str, dict[str, dict[str, float]]] = {}
    for name, cls in SECTIONS.items():
        if name not in raw:
            problems.append(f"[{name}]: missing section")
            continue
        sections[name] = _parse_section(name, cls, raw[name], problems)
        if name in VALVE_SECTIONS and isinstance(raw[name], dict):
            names = [f.name for f in dataclasses.fields(cls)]
            found = _parse_valve_overrides(name, raw[name], names, problems)
            if found:
                overrides[name] = found
    terms = _parse_terms(raw.get("terms", {}), problems)
    components: dict[str, Component] = {}
    comp_tables = raw.get("components", {})
    if not isinstance(comp_tables, dict) or not comp_tables:
        problems.append("[components]: at least one [components.NAME] table is required")
    else:
        for name, table in comp_tables.items():
            comp = _parse_component(name, table, problems)
            if comp is not None:
                components[name] = comp
    if problems:
        raise MachineSheetError(
            f"machine sheet {source} has {len(problems)} problem(s):\n  " + "\n  ".join(problems)
        )
    return Machine(
        **sections,
        components=components,
        raw=raw,
        source=source,
        valve_overrides=overrides,
        terms=terms,
        text=text,
    )


def load_machine(path: str | Path | None = None) -> Machine:
    """Load a machine sheet from ``path``, or the packaged LF60 sheet when ``path`` is None."""
    if path is None:
        text = _packaged_text()
        source = DEFAULT_SHEET
    else:
        p = Path(path)
        try:
            text = p.read_text("utf-8")
        except OSError as exc:
            raise MachineSheetError(f"cannot read machine sheet {p}: {exc.strerror}") from None
        source = str(p)
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise MachineSheetError(f"machine sheet {source} is not valid TOML: {exc}") from None
    return parse_sheet(raw, source=source, text=text)
