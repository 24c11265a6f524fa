"""Machine parameter sheet: load, validate and hold the LF60 parameters as frozen objects.

A sheet (TOML) has the sections of ``lfwbatch/machine/lf60.toml``. Every entry is a table
``{value, unit, source, [note], [value_si, unit_si]}``: where ``value_si`` is present it is the
SI value, otherwise ``value`` is already SI in ``unit`` (the rule of the sheet's header).
Components (weld recipes) are plain tables under ``[components.NAME]``.

Validation is strict: an unknown or missing section or key, a unit outside
:data:`KNOWN_UNITS`, or a non-physical value is a :class:`~lfwbatch.errors.MachineSheetError`
that names the key. Calibrated and extended sheets are written in the same format
(:func:`lfwbatch.machine.writer.dump_sheet`), so a user can diff them with the original.
"""

from __future__ import annotations

import copy
import dataclasses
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
        "N/m", "Pa", "US gal/min", "bar", "bit", "cm^2", "cm^3", "dB", "deg", "rad", "degC",
        "kN per bar", "kg", "l", "l/min at 70 bar", "l/min", "l/min/bar", "m", "m/s", "m/s^2",
        "m^2", "m^3", "m^3/s", "m^3/s/Pa", "m^3/s/Pa^0.5", "mm", "ms", "period", "rad/s", "s",
        "s/m", "sample",
    }
)  # fmt: skip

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


_SECTIONS: dict[str, type] = {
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

    @property
    def sha256(self) -> str:
        """Hash of the sheet's numeric content (key order and comments do not matter)."""
        blob = json.dumps(_numeric_content(self.raw), sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()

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
            section, _, key = dotted.partition(".")
            if section == "components":
                name, _, field = key.rpartition(".")
                table = raw.get("components", {}).get(name)
                if not isinstance(table, dict) or isinstance(table.get(field, ""), str):
                    raise MachineSheetError(
                        f"cannot set {dotted!r}: no such number in the sheet's components"
                    )
                table[field] = float(si)
                continue
            entry = raw.get(section, {}).get(key)
            if not isinstance(entry, dict):
                raise MachineSheetError(f"cannot set {dotted!r}: no such entry in the sheet")
            entry["value_si" if "value_si" in entry else "value"] = float(si)
            if note:
                entry["source"] = note
        return parse_sheet(raw, source=self.source)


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
        out[name] = {k: _si_value(e) for k, e in section.items() if isinstance(e, dict)}
    return out


def _si_value(entry: dict[str, Any]) -> float:
    return float(entry["value_si"] if "value_si" in entry else entry["value"])


def _entry_value(section: str, key: str, entry: Any, problems: list[str]) -> float:
    where = f"{section}.{key}"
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
    if not math.isfinite(value):
        problems.append(f"{where}: value must be finite, got {value}")
    elif value < 0 and where not in NEGATIVE_ALLOWED:
        problems.append(f"{where}: negative value {value} is not physical; it must be >= 0")
    elif value == 0 and where not in ZERO_ALLOWED and where not in NEGATIVE_ALLOWED:
        problems.append(f"{where}: zero is not physical here; it must be > 0")
    return value


def _parse_section(section: str, cls: type, table: Any, problems: list[str]) -> Any:
    if not isinstance(table, dict):
        problems.append(f"[{section}]: expected a table")
        return None
    names = [f.name for f in dataclasses.fields(cls)]
    for key in table:
        if key not in names:
            problems.append(f"{section}.{key}: unknown key; valid keys: {', '.join(names)}")
    values = {}
    for key in names:
        if key not in table:
            problems.append(f"{section}.{key}: missing key")
            values[key] = math.nan
        else:
            values[key] = _entry_value(section, key, table[key], problems)
    return cls(**values)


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


def parse_sheet(raw: dict[str, Any], source: str = "<sheet>") -> Machine:
    """Validate a parsed sheet and build the :class:`Machine`; all problems in one error."""
    problems: list[str] = []
    allowed = set(_SECTIONS) | {"meta", "components"}
    for name in raw:
        if name not in allowed:
            problems.append(f"[{name}]: unknown section; valid: {', '.join(sorted(allowed))}")
    sections = {}
    for name, cls in _SECTIONS.items():
        if name not in raw:
            problems.append(f"[{name}]: missing section")
            continue
        sections[name] = _parse_section(name, cls, raw[name], problems)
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
    return Machine(**sections, components=components, raw=raw, source=source)


def load_machine(path: str | Path | None = None) -> Machine:
    """Load a machine sheet from ``path``, or the packaged LF60 sheet when ``path`` is None."""
    if path is None:
        text = resources.files("lfwbatch.machine").joinpath(DEFAULT_SHEET).read_text("utf-8")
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
    return parse_sheet(raw, source=source)
