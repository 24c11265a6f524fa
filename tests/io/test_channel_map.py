"""Channel maps: foreign exports (other names, bar, mm, kN, ms, V, absolute time) read right."""

from __future__ import annotations

import json
import tomllib
from datetime import datetime, timedelta
from pathlib import Path

import numpy as np
import polars as pl
import pyarrow.parquet as pq
import pytest

from lfwbatch.channels import ALL_CHANNELS, REQUIRED_METADATA
from lfwbatch.errors import ChannelMapError
from lfwbatch.io.channel_map import ATMOSPHERE_PA, load_channel_map, parse_channel_map
from lfwbatch.io.options import ReadOptions, read_options
from lfwbatch.io.recording import load_recording, read_weld

#: contract channel -> (export column, unit, factor SI -> export, extra map keys)
EXPORT = {
    "command_position_m": ("Cmd Pos [mm]", "mm", 1e3, {}),
    "position_m": ("Pos [mm]", "mm", 1e3, {}),
    "force_n": ("Load [kN]", "kN", -1e-3, {"sign": -1}),  # load cell mounted the other way
    "actuator_p1_pa": ("P1 [bar]", "bar", 1e-5, {}),
    "actuator_p2_pa": ("P2 [bar]", "bar", 1e-5, {}),
    "resonator_p1_pa": ("PR1 [bar a]", "bar(a)", None, {}),
    "resonator_p2_pa": ("PR2 [psi]", "psi", 1 / 6894.757293168361, {}),
    "resonator_load_n": ("Res load [kN]", "kN", 1e-3, {}),
    "stroke_m": ("LVDT [um]", "µm", 1e6, {}),
    "forge_force_n": ("Forge [lbf]", "lbf", 1 / 4.4482216152605, {}),
    "servo_drive": ("Drive [V]", "V", 10.0, {"scale": 0.1}),  # +-10 V = +-1
}


def _export(weld, folder, time_column="Time [ms]", time_values=None, sep=","):
    """Write ``weld`` as a foreign CSV (no sidecar) and the channel map that reads it."""
    cols = {time_column: weld.time_s * 1e3 if time_values is None else time_values}
    lines = []
    for name in ALL_CHANNELS:
        if name not in weld.channels:
            continue
        if name not in EXPORT:
            cols[name] = weld[name]
            continue
        column, unit, factor, extra = EXPORT[name]
        x = weld[name]
        cols[column] = (x + ATMOSPHERE_PA) * 1e-5 if unit == "bar(a)" else x * factor
        keys = "".join(f", {k} = {v}" for k, v in extra.items())
        lines.append(f'{name} = {{ column = "{column}", unit = "{unit}"{keys} }}')
    csv = folder / "export_0042.csv"
    pl.DataFrame(cols).write_csv(csv, separator=sep)
    meta = "\n".join(
        f"{k} = {json.dumps(weld.metadata[k])}" for k in REQUIRED_METADATA if k != "weld_id"
    )
    unit = "ms" if time_values is None else ("iso" if time_column == "Stamp" else "epoch_ms")
    text = (
        f'[csv]\nseparator = "{sep}"\n\n[time]\ncolumn = "{time_column}"\nunit = "{unit}"\n\n'
        "[channels]\n" + "\n".join(lines) + f'\n\n[metadata]\nweld_id = "{{stem}}"\n{meta}\n'
    )
    cmap = folder / "plant.toml"
    cmap.write_text(text, encoding="utf-8")
    return csv, cmap


def _assert_same_samples(got, weld, time_atol):
    np.testing.assert_allclose(got.time_s, weld.time_s, rtol=0, atol=time_atol)  # [s]
    assert set(got.channels) == set(weld.channels)
    for name, x in weld.channels.items():
        scale = float(np.nanmax(np.abs(x))) or 1.0
        # unit conversion rounding only: 1e-12 of the channel's range
        np.testing.assert_allclose(got[name], x, rtol=0, atol=1e-12 * scale, err_msg=name)


def test_foreign_export_reads_through_a_channel_map(tmp_path, weld):
    csv, cmap = _export(weld, tmp_path)
    got = read_weld(csv, read_options(channels=cmap))
    _assert_same_samples(got, weld, time_atol=1e-12)
    assert got.weld_id == "export_0042" and got.component == weld.component
    assert got.processing[0] == "channel_map:plant.toml"


def test_semicolon_separator(tmp_path, weld):
    csv, cmap = _export(weld, tmp_path, sep=";")
    _assert_same_samples(read_weld(csv, read_options(channels=cmap)), weld, time_atol=1e-12)


def test_absolute_iso_time_stamps(tmp_path, weld):
    start = datetime.fromisoformat("2024-05-06T08:30:00.250000+02:00")
    stamps = [(start + timedelta(seconds=float(t))).isoformat() for t in weld.time_s]
    csv, cmap = _export(weld, tmp_path, time_column="Stamp", time_values=stamps)
    got = read_weld(csv, read_options(channels=cmap))
    # ISO text carries microseconds: within 1 us of the true time
    _assert_same_samples(got, weld, time_atol=1e-6)


def test_absolute_epoch_milliseconds(tmp_path, weld):
    epoch_ms = 1.7149788e12 + weld.time_s * 1e3
    csv, cmap = _export(weld, tmp_path, time_column="Epoch", time_values=epoch_ms)
    got = read_weld(csv, read_options(channels=cmap))
    # float64 epoch milliseconds resolve about 0.25 us
    _assert_same_samples(got, weld, time_atol=1e-6)


def test_map_without_metadata_and_no_sidecar_is_reported(tmp_path, weld):
    csv, cmap = _export(weld, tmp_path)
    text = cmap.read_text(encoding="utf-8").split("[metadata]")[0]
    cmap.write_text(text, encoding="utf-8")
    got, problems, _ = load_recording(csv, read_options(channels=cmap))
    assert got is None
    [p] = problems.errors
    assert p.kind == "missing_sidecar"
    assert "the CSV has no sidecar export_0042.json" in p.message


def test_mapped_column_missing_names_the_map(tmp_path, weld):
    csv, cmap = _export(weld, tmp_path)
    frame = pl.read_csv(csv).drop("P1 [bar]")
    frame.write_csv(csv)
    _, problems, _ = load_recording(csv, read_options(channels=cmap))
    [p] = problems.errors
    assert p.kind == "missing_column"
    assert "no column 'P1 [bar]' (named in channel map plant.toml)" in p.message
    # the map already names it: the fix is the map's name, and the file's columns say which
    assert p.fix.startswith("the file has no column 'P1 [bar]': correct the map's column name")
    assert "'P2 [bar]'" in p.fix and "map the export's column onto it" not in p.fix


def test_unknown_unit_is_an_error_naming_map_column_and_known_units(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text('[channels]\nactuator_p1_pa = { column = "P1", unit = "atm" }\n')
    with pytest.raises(ChannelMapError) as exc:
        load_channel_map(path)
    text = str(exc.value)
    assert str(path) in text
    assert "unknown unit 'atm' for column 'P1'" in text
    assert "known pressure units: Pa, hPa, kPa, MPa, mbar, bar" in text


def test_every_map_problem_is_reported_at_once():
    raw = {
        "time": {"column": "t", "unit": "minutes"},
        "channels": {
            "position_m": {"column": "x", "unit": "bar"},
            "servo_drive": {"column": "d", "unit": "V"},
            "force_n": {"column": "f", "unit": "kN", "sign": 2, "gain": 1},
            "colour": {"column": "c", "unit": "1"},
        },
        "metadata": {"frequency_hz": "fifty", "operator": "x"},
        "extras": {},
    }
    with pytest.raises(ChannelMapError) as exc:
        parse_channel_map(raw, "plant.toml")
    text = str(exc.value)
    for fragment in (
        "channel map plant.toml has 9 problem(s)",
        "[extras]: unknown section",
        "unknown time unit 'minutes'",
        "'bar' is a pressure unit but position_m is a length",
        "unit 'V' needs an explicit scale",
        "channels.force_n.gain: unknown key",
        "channels.force_n.sign: must be 1 or -1",
        "channels.colour: unknown channel",
        "metadata frequency_hz must be a number, got 'fifty'",
        "unknown metadata key 'operator'",
    ):
        assert fragment in text


def test_conversions_of_units():
    cmap = parse_channel_map(
        {
            "channels": {
                "actuator_p1_pa": {"column": "a", "unit": "psia"},
                "upset_m": {"column": "u", "unit": "mm", "offset": -1.0},
                "valve_a_temp_c": {"column": "k", "unit": "K"},
                "acceleration_m_s2": {"column": "g", "unit": "g"},
            }
        }
    )
    one = np.array([1.0])
    # exact to float64 rounding: 1e-9 relative
    assert cmap.spec("actuator_p1_pa").to_si(one * 14.6959488) == pytest.approx(0.0, abs=1e-3)
    assert cmap.spec("upset_m").to_si(one * 3.0) == pytest.approx(2e-3, rel=1e-9)
    assert cmap.spec("valve_a_temp_c").to_si(one * 300.0) == pytest.approx(26.85, rel=1e-9)
    assert cmap.spec("acceleration_m_s2").to_si(one) == pytest.approx(9.80665, rel=1e-9)


def test_map_defaults_lose_to_meta_option(tmp_path, weld):
    csv, cmap = _export(weld, tmp_path)
    opts = read_options(channels=cmap, meta=["component=blisk-b"])
    assert opts.defaults()["component"] == "blisk-b"
    assert read_weld(csv, opts).component == "blisk-b"
    assert ReadOptions().defaults() == {}


def test_the_documented_example_is_a_valid_map():
    doc = (Path(__file__).parents[2] / "docs" / "channel-map.md").read_text(encoding="utf-8")
    example = doc.split("```toml\n", 1)[1].split("```", 1)[0]
    cmap = parse_channel_map(tomllib.loads(example), "docs/channel-map.md")
    assert cmap.separator == ";" and cmap.time.unit == "ms"
    assert cmap.spec("force_n").sign == -1.0 and cmap.spec("servo_drive").unit == "V"
    assert cmap.metadata["weld_id"] == "{stem}" and cmap.metadata["frequency_hz"] == 50.0


def test_native_datetime_column_in_parquet(tmp_path, weld):
    start = datetime.fromisoformat("2024-05-06T08:30:00+02:00")
    stamps = pl.Series("Stamp", [start + timedelta(seconds=float(t)) for t in weld.time_s])
    frame = pl.DataFrame({"Stamp": stamps, **weld.channels})
    path = tmp_path / "w.parquet"
    table = frame.to_arrow().replace_schema_metadata({"lfw": json.dumps(weld.metadata)})
    pq.write_table(table, path)
    cmap = tmp_path / "m.toml"
    cmap.write_text('[time]\ncolumn = "Stamp"\nunit = "iso"\n')
    got = read_weld(path, read_options(channels=cmap))
    # date-times carry microseconds: within 1 us
    np.testing.assert_allclose(got.time_s, weld.time_s, rtol=0, atol=1e-6)
