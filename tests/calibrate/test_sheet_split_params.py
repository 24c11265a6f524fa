"""Sheet writer, parameter names and the held-out split (no simulation)."""

from __future__ import annotations

import difflib
import tomllib

import pytest

from lfwbatch.calibrate.parameters import default_names, requested, resolve, x_bounds
from lfwbatch.calibrate.sheet import Change, sheet_text, write_calibrated
from lfwbatch.calibrate.split import WeldRef, split
from lfwbatch.errors import LfwError
from lfwbatch.machine import load_machine


def test_calibrated_sheet_changes_only_the_fitted_lines(tmp_path):
    m = load_machine()
    bulk, pre = resolve(m, ["fluid.bulk_modulus", "components.cap.resonator_precharge_pa"], {"cap"})
    changes = [Change(bulk, 0.75e9, (0.74e9, 0.76e9)), Change(pre, 1.9e6, (1.88e6, 1.92e6))]
    out = write_calibrated(m, changes, 6, "2026-12-17", tmp_path / "cal.toml")
    before, after = sheet_text(m).splitlines(), out.read_text().splitlines()
    diff = [d for d in difflib.unified_diff(before, after, n=0, lineterm="")
            if d[:1] in "+-" and not d.startswith(("+++", "---"))]  # fmt: skip
    changed = sorted(d[1:].split("=")[0].strip() for d in diff)
    # bulk modulus (-/+), pre-charge and source of [components.cap] (-/+), its new ci95 (+)
    assert changed == sorted(["bulk_modulus"] * 2 + ["resonator_precharge_pa"] * 2
                             + ["source"] * 2 + ["ci95"])  # fmt: skip
    raw = tomllib.loads(out.read_text())
    entry = raw["fluid"]["bulk_modulus"]
    assert entry["value"] == pytest.approx(0.75) and entry["unit"] == "GPa"  # own unit
    assert entry["value_si"] == 0.75e9 and entry["ci95"] == [0.74, 0.76]
    assert entry["source"] == "calibrated from 6 welds on 2026-12-17"
    assert raw["components"]["cap"]["ci95"] == {"resonator_precharge_pa": [1.88e6, 1.92e6]}
    cal = load_machine(out)
    assert cal.fluid.bulk_modulus == 0.75e9
    assert cal.component("cap").resonator_precharge_pa == 1.9e6


def test_a_stand_in_says_so_in_the_sheet_and_loses_the_mark_when_identifiable(tmp_path):
    """A value fitted in the stead of a held partner is not its own value: its entry says
    what it stands in for (before: a plain "calibrated from" and a narrow ci95 that read as
    certain). Calibrated again as identifiable, the mark goes."""
    m = load_machine()
    (fn,) = resolve(m, ["pilot.natural_frequency"], set())
    first = write_calibrated(
        m, [Change(fn, 3600.0, (3590.0, 3610.0), ("pilot.damping_ratio",))], 6, "2026-12-24",
        tmp_path / "a.toml",
    )  # fmt: skip
    entry = tomllib.loads(first.read_text())["pilot"]["natural_frequency"]
    assert entry["source"].startswith("calibrated from 6 welds on 2026-12-24, standing in for")
    assert entry["stands_in_for"] == ["pilot.damping_ratio"]
    assert load_machine(first).pilot.natural_frequency == 3600.0
    again = load_machine(first)
    (fn,) = resolve(again, ["pilot.natural_frequency"], set())
    second = write_calibrated(
        again, [Change(fn, 3650.0, (3640.0, 3660.0))], 8, "2026-12-25", tmp_path / "b.toml"
    )
    entry = tomllib.loads(second.read_text())["pilot"]["natural_frequency"]
    assert entry["source"] == "calibrated from 8 welds on 2026-12-25"
    assert "stands_in_for" not in entry


def test_parameter_names_bounds_and_scaling():
    m = load_machine()
    names = default_names({"blisk-a", "cap"})
    assert "components.blisk-a.resonator_precharge_pa" in names
    assert "components.blisk-b.resonator_precharge_pa" not in names
    params = resolve(m, ["weld.falling_slope", "components.*.resonator_precharge_pa"], {"cap"})
    slope, pre = params
    assert pre.name == "components.cap.resonator_precharge_pa" and pre.unit == "Pa"
    assert slope.x(slope.prior) == -1.0  # scaled by the prior's magnitude
    lo, hi = x_bounds(params)
    assert list(lo) == [-2.0, 0.5] and list(hi) == [-0.5, 2.0]
    with pytest.raises(LfwError) as info:
        resolve(m, ["fluid.nope", "meta.schema", "components.blisk-b.resonator_precharge_pa",
                    "actuator.coulomb_friction"], {"cap"})  # fmt: skip
    text = str(info.value)
    assert "unknown parameter(s) fluid.nope, meta.schema" in text
    assert "no weld of component 'blisk-b'" in text
    assert "actuator.coulomb_friction: prior is 0.0" in text


def test_bad_bounds_are_the_sheets_fault_named_with_the_sheet(tmp_path):
    """The default set has no --params, and the message began "--params:" all the same,
    naming neither the sheet nor the bounds given."""
    from lfwbatch.errors import MachineSheetError

    text = load_machine().text.replace(
        'value_si = 0.9e9, unit_si = "Pa",', 'value_si = 0.9e9, unit_si = "Pa", bounds = [2, 1],'
    )
    sheet = tmp_path / "site.toml"
    sheet.write_text(text)
    m = load_machine(sheet)
    with pytest.raises(MachineSheetError) as info:
        resolve(m, requested(None, {"cap"}), {"cap"})
    assert str(info.value) == (
        f"machine sheet {m.source}: fluid.bulk_modulus: bounds = [2, 1] must be [low, high] in "
        "GPa with low < 0.9 (the value) < high; correct them in the sheet"
    )
    with pytest.raises(LfwError, match=r"^--params: unknown parameter\(s\) fluid.nope.*; "
                       r"machine sheet .*site.toml: fluid.bulk_modulus: bounds"):  # fmt: skip
        resolve(m, ["fluid.nope", "fluid.bulk_modulus"], {"cap"})


def _refs(spec: str) -> list[WeldRef]:
    return [
        WeldRef(f"{i}.parquet", f"w{i}", c, f"2024-01-0{i + 1}T08:00") for i, c in enumerate(spec)
    ]


def test_held_out_split_is_deterministic_and_keeps_every_component_fitted():
    refs = _refs("aabbbc")
    fit, held = split(refs, 2)
    assert [w.weld_id for w in held] == ["w1", "w4"]  # latest of b (most welds), then of a/b
    assert split(list(reversed(refs)), 2) == (fit, held)
    assert all(any(f.component == h.component for f in fit) for h in held)
    with pytest.raises(LfwError, match="every component has a single weld .a: 1, b: 1, c: 1"):
        split(_refs("abc"), 1)  # no --held-out of the user's to blame
    with pytest.raises(LfwError, match="--held-out 2: only 1 weld.s. can be held out"):
        split(_refs("aabc"), 2)
    with pytest.raises(LfwError, match="--held-out must be between 1 and"):
        split(refs, 0)


def test_the_latest_weld_is_held_out_whatever_the_utc_offsets():
    """started_at was sorted as text: on the night the clocks go back, 02:15+01:00 (01:15
    UTC) sorted before 02:30+02:00 (00:30 UTC), and the earlier weld was held out as the
    latest."""
    refs = [
        WeldRef("c.parquet", "c", "a", "2024-10-27T01:00:00+02:00"),
        WeldRef("a.parquet", "a", "a", "2024-10-27T02:30:00+02:00"),
        WeldRef("b.parquet", "b", "a", "2024-10-27T02:15:00+01:00"),
        WeldRef("z.parquet", "z", "a", "2024-10-27T00:50:00Z"),
    ]
    fit, held = split(refs, 1)
    assert [w.weld_id for w in held] == ["b"] and [w.weld_id for w in fit] == ["c", "a", "z"]


def test_a_terms_parameter_has_a_zero_prior_scaled_by_its_bound_and_its_table_is_added(tmp_path):
    m = load_machine()
    (gain,) = resolve(m, ["terms.sensor-gain.position_gain"], {"cap"})
    assert (gain.prior, gain.unit, gain.lower, gain.upper) == (0.0, "1", -0.02, 0.02)
    assert gain.scale == 0.02 and gain.x(gain.prior) == 0.0
    assert [list(b) for b in x_bounds([gain])] == [[-1.0], [1.0]]
    assert "terms.sensor-gain.position_gain" not in default_names({"cap"})
    # +NAME adds to the default set; plain names replace it
    assert requested(["+terms.sensor-gain.position_gain"], {"cap"}) == [
        *default_names({"cap"}),
        "terms.sensor-gain.position_gain",
    ]
    assert requested(["fluid.bulk_modulus", "+weld.v0"], {"cap"}) == [
        "fluid.bulk_modulus",
        "weld.v0",
    ]
    assert requested(None, {"cap"}) == default_names({"cap"})
    with pytest.raises(LfwError, match="unknown parameter"):
        resolve(m, ["terms.sensor-gain.nope", "terms.no-such-term.gain"], {"cap"})
    out = write_calibrated(
        m, [Change(gain, -7.9e-4, (-8.1e-4, -7.7e-4))], 6, "2026-12-23", tmp_path / "cal.toml"
    )
    before, after = sheet_text(m).splitlines(), out.read_text().splitlines()
    added = [d[1:] for d in difflib.unified_diff(before, after, n=0, lineterm="")
             if d[:1] == "+" and not d.startswith("+++")]  # fmt: skip
    assert not any(d[:1] == "-" and not d.startswith("---")
                   for d in difflib.unified_diff(before, after, lineterm=""))  # fmt: skip
    assert added[0] == "[terms.sensor-gain]" and added[1].startswith("position_gain = {")
    assert after.index("[terms.sensor-gain]") < after.index("[components.blisk-a]")
    # the comment above the components stays with them
    assert (
        after[after.index("[components.blisk-a]") - 1]
        == before[before.index("[components.blisk-a]") - 1]
    )
    entry = tomllib.loads(out.read_text())["terms"]["sensor-gain"]["position_gain"]
    assert entry["ci95"] == [-8.1e-4, -7.7e-4] and entry["source"].startswith("calibrated")
    assert load_machine(out).terms == {"sensor-gain": {"position_gain": -7.9e-4}}


def test_the_reports_value_plot_takes_a_zero_prior():
    """A term's parameter (prior 0) sits on the plot's axis at 1 + value / bound."""
    from types import SimpleNamespace

    from lfwbatch.calibrate.report import _relative, _values_plot
    from lfwbatch.calibrate.run import ParameterResult

    gain = ParameterResult("terms.sensor-gain.position_gain", "", 0.0, -4e-4, (-5e-4, -3e-4),
                           "1", True, "", -0.02, 0.02)  # fmt: skip
    bulk = ParameterResult("fluid.bulk_modulus", "", 9e8, 7.2e8, (7.1e8, 7.3e8), "Pa", True,
                           "", 4.5e8, 1.8e9)  # fmt: skip
    assert _relative(gain, -4e-4) == pytest.approx(0.98) and _relative(gain, 0.02) == 2.0
    assert _relative(bulk, 7.2e8) == pytest.approx(0.8)
    assert _values_plot(SimpleNamespace(parameters=(gain, bulk)))
