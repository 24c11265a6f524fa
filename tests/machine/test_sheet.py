"""The machine sheet loader: the packaged LF60 sheet, and every kind of bad sheet."""

from __future__ import annotations

import copy
import dataclasses
import tomllib
from importlib import resources
from pathlib import Path

import pytest

from lfwbatch.errors import MachineSheetError
from lfwbatch.machine import load_machine, parse_sheet


@pytest.fixture
def raw() -> dict:
    text = resources.files("lfwbatch.machine").joinpath("lf60.toml").read_text("utf-8")
    return tomllib.loads(text)


def test_packaged_sheet_loads_with_si_values():
    m = load_machine()
    assert m.fluid.bulk_modulus == 0.9e9  # value_si of "0.9 GPa"
    assert m.actuator.piston_area == pytest.approx(4.196e-2)  # value_si of "419.6 cm^2"
    assert m.supply.supply_pressure == 200e5  # value already SI
    assert set(m.components) == {"blisk-a", "blisk-b", "blisk-c", "cap", "plate"}
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.actuator.piston_area = 1.0  # type: ignore[misc]


def test_shipped_sheet_is_the_shared_one():
    """The packaged default is the project's shared sheet, unchanged (keys and sections kept)."""
    shared = Path(__file__).resolve().parents[3] / "shared" / "machine" / "lf60.toml"
    if not shared.exists():
        pytest.skip(f"no shared sheet at {shared} (outside the project's workspace)")
    packaged = resources.files("lfwbatch.machine").joinpath("lf60.toml").read_bytes()
    assert packaged == shared.read_bytes()


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda r: r["actuator"].update(bogus={"value": 1, "unit": "m"}), "actuator.bogus: unknown key"),
        (lambda r: r["actuator"].pop("piston_mass"), "actuator.piston_mass: missing key"),
        (lambda r: r["fluid"]["bulk_modulus"].update(unit_si="furlong"), "fluid.bulk_modulus: unknown unit_si 'furlong'"),
        (lambda r: r["actuator"]["oil_volume_total"].update(value_si=-1.0), "actuator.oil_volume_total: negative value"),
        (lambda r: r["resonator"]["piston_area"].update(value=0.0), "resonator.piston_area: zero is not physical"),
        (lambda r: r["components"]["blisk-a"].update(frequency_hz=-5), "components.blisk-a.frequency_hz: must be a positive number"),
        (lambda r: r.update(extra={}), "[extra]: unknown section"),
        # a value in a non-SI unit read as SI, or edited without its value_si
        (lambda r: r["fluid"]["bulk_modulus"].pop("value_si"), "fluid.bulk_modulus: GPa is not an SI unit"),
        (lambda r: r["controller"]["outer_ki"].pop("value_si"), "controller.outer_ki: 1/sample is not an SI unit"),
        (lambda r: r["fluid"]["bulk_modulus"].update(value=1.5), "fluid.bulk_modulus: value 1.5 GPa is 1.5e+09 Pa, but value_si is 9e+08 Pa"),
        (lambda r: r["pilot"]["natural_frequency"].update(value=800), "pilot.natural_frequency: value 800 Hz is 5026.55 rad/s"),
    ],
)  # fmt: skip
def test_bad_sheets_name_the_key(raw, edit, message):
    bad = copy.deepcopy(raw)
    edit(bad)
    with pytest.raises(MachineSheetError, match=None) as info:
        parse_sheet(bad, source="bad.toml")
    assert message in str(info.value)
    assert "bad.toml" in str(info.value)


def test_every_problem_is_reported_at_once(raw):
    bad = copy.deepcopy(raw)
    bad["actuator"].pop("piston_mass")
    bad["pilot"]["delay"]["unit"] = "fortnight"
    with pytest.raises(MachineSheetError) as info:
        parse_sheet(bad)
    assert "2 problem(s)" in str(info.value)


def test_with_values_changes_si_values_and_the_hash():
    m = load_machine()
    m2 = m.with_values({"resonator.precharge_pressure": 1.6e6}, note="calibrated")
    assert m2.resonator.precharge_pressure == 1.6e6
    assert m2.sha256 != m.sha256
    assert m2.raw["resonator"]["precharge_pressure"]["source"] == "calibrated"
    with pytest.raises(MachineSheetError, match="no such entry"):
        m.with_values({"resonator.nothing": 1.0})


def test_with_values_sets_a_component_number_and_leaves_its_source():
    m = load_machine()
    m2 = m.with_values({"components.blisk-a.resonator_precharge_pa": 1.2e6})
    assert m2.component("blisk-a").resonator_precharge_pa == 1.2e6
    assert m2.component("blisk-b") == m.component("blisk-b")
    assert m2.component("blisk-a").source == m.component("blisk-a").source
    with pytest.raises(MachineSheetError, match="no such number"):
        m.with_values({"components.blisk-a.weld_kind": 1.0})
    with pytest.raises(MachineSheetError, match="no such number"):
        m.with_values({"components.nothing.resonator_precharge_pa": 1.0})


def test_calibrated_intervals_are_checked_and_left_out_of_the_hash(raw):
    good = copy.deepcopy(raw)
    good["fluid"]["bulk_modulus"]["ci95"] = [0.7, 0.8]
    good["components"]["blisk-a"]["ci95"] = {"resonator_precharge_pa": [1.1e6, 1.2e6]}
    assert parse_sheet(good).sha256 == parse_sheet(raw).sha256
    bad = copy.deepcopy(raw)
    bad["fluid"]["bulk_modulus"]["ci95"] = [0.8, 0.7]
    bad["components"]["blisk-a"]["ci95"] = {"weld_kind": [1, 2], "forge_force_n": "wide"}
    with pytest.raises(MachineSheetError) as info:
        parse_sheet(bad)
    text = str(info.value)
    assert "3 problem(s)" in text
    assert "fluid.bulk_modulus.ci95: expected [low, high]" in text
    assert "components.blisk-a.ci95.weld_kind: not a number of the recipe" in text
    assert "components.blisk-a.ci95.forge_force_n: expected [low, high]" in text


def test_unreadable_and_invalid_toml_files(tmp_path):
    with pytest.raises(MachineSheetError, match="cannot read machine sheet"):
        load_machine(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[supply\n")
    with pytest.raises(MachineSheetError, match="not valid TOML"):
        load_machine(bad)


def test_a_zero_entry_in_a_non_si_unit_set_to_a_value_gets_value_si(raw):
    """``kN per bar`` holds 0 without ``value_si``; a value set there is written in its own
    unit beside ``value_si`` / ``unit_si``, so the written sheet loads."""
    m = parse_sheet(raw, source="lf60.toml").with_values(
        {"fourth_stage.flow_force_per_land_1": 4e-4}
    )
    entry = m.raw["fourth_stage"]["flow_force_per_land_1"]
    assert entry["unit"] == "kN per bar" and entry["value"] == pytest.approx(0.04)
    assert entry["value_si"] == 4e-4 and entry["unit_si"] == "N/Pa"
    assert m.fourth_stage.flow_force_per_land_1 == 4e-4


def test_a_changed_component_number_is_written_back_and_nothing_else_moves(tmp_path: Path):
    from lfwbatch.machine.writer import sheet_text

    m = load_machine()
    key = "components.blisk-a.resonator_precharge_pa"
    text = sheet_text(m.with_values({key: 1.9e6}))
    back = parse_sheet(tomllib.loads(text))
    assert back.component("blisk-a").resonator_precharge_pa == 1.9e6
    assert (
        back.component("blisk-b").resonator_precharge_pa
        == m.component("blisk-b").resonator_precharge_pa
    )
    changed = [
        (a, b) for a, b in zip(sheet_text(m).splitlines(), text.splitlines(), strict=True) if a != b
    ]
    assert changed == [("resonator_precharge_pa = 15.7e5", "resonator_precharge_pa = 1900000.0")]


@pytest.mark.parametrize(
    ("section", "key"), [("fluid", "bulk_modulus"), ("actuator", "piston_mass"), ("pilot", "delay")]
)
def test_a_missing_key_says_what_to_add_and_the_line_it_gives_loads(raw, section, key):
    bad = copy.deepcopy(raw)
    bad[section].pop(key)
    with pytest.raises(MachineSheetError) as info:
        parse_sheet(bad, source="bad.toml")
    hint = str(info.value).split("has it: ", 1)[1].strip()
    fixed = copy.deepcopy(bad)
    fixed[section].update(tomllib.loads(hint))  # the suggested line, pasted into [section]
    assert getattr(getattr(parse_sheet(fixed), section), key) == getattr(
        getattr(parse_sheet(raw), section), key
    )
