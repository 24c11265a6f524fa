"""``lfwbatch check``: conformant files pass; each kind of bad input exits 2 with its message."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import polars as pl
import pyarrow.parquet as pq
import pytest

from lfwbatch.channels import PHASES, TIME
from lfwbatch.io.recording import write_weld
from lfwbatch.io.weld import Weld
from tests.weldfactory import Cycle, make_weld

#: A 1.3 s weld cycle keeps the many files of these tests small.
CYCLE = Cycle(0.2, 0.1, 0.3, 0.3, 0.1, 0.3)


@pytest.fixture
def small() -> Weld:
    return make_weld(cycle=CYCLE)


def _frame(weld: Weld) -> pl.DataFrame:
    return pl.DataFrame({TIME: weld.time_s, **weld.channels})


def _csv(folder: Path, frame: pl.DataFrame, meta: dict | None, name: str = "w") -> Path:
    path = folder / f"{name}.csv"
    frame.write_csv(path)
    if meta is not None:
        path.with_suffix(".json").write_text(json.dumps(meta))
    return path


def _parquet(folder: Path, frame: pl.DataFrame, meta: dict | None) -> Path:
    path = folder / "w.parquet"
    table = frame.to_arrow()
    if meta is not None:
        table = table.replace_schema_metadata({"lfw": json.dumps(meta)})
    pq.write_table(table, path)
    return path


def _changed(weld: Weld, **channels: np.ndarray) -> Weld:
    return Weld(weld.time_s, {**weld.channels, **channels}, weld.metadata, weld.sample_rate_hz)


def _scaled(weld: Weld, name: str, factor: float) -> Weld:
    return _changed(weld, **{name: weld[name] * factor})


def _spiked(weld: Weld, name: str, value: float) -> Weld:
    x = weld[name].copy()
    x[300:305] = value
    return _changed(weld, **{name: x})


def _nan_run(weld: Weld, name: str, n: int) -> Weld:
    x = weld[name].copy()
    x[400 : 400 + n] = np.nan
    return _changed(weld, **{name: x})


def _cut(path: Path, keep: float) -> Path:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])
    return path


def _text_cell(w: Weld, d: Path) -> list[Path]:
    frame = (
        _frame(w)
        .cast(pl.String)
        .with_columns(
            pl.when(pl.int_range(pl.len()) == 100)
            .then(pl.lit("abc"))
            .otherwise(pl.col("force_n"))
            .alias("force_n")
        )
    )
    return [_csv(d, frame, w.metadata)]


def _time_edit(w: Weld, d: Path, how: str) -> list[Path]:
    t = w.time_s.copy()
    if how == "duplicate":
        t[200] = t[199]
    elif how == "back":
        t[200], t[201] = t[201], t[200]
    return [_csv(d, _frame(w).with_columns(pl.Series(TIME, t)), w.metadata)]


def _decimated(w: Weld, d: Path) -> list[Path]:
    meta = {**w.metadata, "sample_rate_hz": 2048.0 / 5}
    return [_csv(d, _frame(w).gather_every(5), meta)]


def _two_same_ids(w: Weld, d: Path) -> list[Path]:
    return [write_weld(w, d / "a.parquet"), write_weld(w, d / "b.csv")]


def _meta(w: Weld, **changes) -> dict:
    meta = {**w.metadata, **changes}
    return {k: v for k, v in meta.items() if v is not None}


#: (id, builder(weld, folder) -> paths, problem kind, message regex)
BAD = [
    ("missing column", lambda w, d: [_parquet(d, _frame(w).drop("position_m"), w.metadata)],
     "missing_column", r"column position_m: required channel position_m is missing"),
    ("missing metadata key", lambda w, d: [_csv(d, _frame(w), _meta(w, component=None))],
     "missing_metadata", r"required metadata key 'component' is missing from sidecar w\.json"),
    ("no lfw metadata", lambda w, d: [_parquet(d, _frame(w), None)],
     "missing_metadata", r"the Parquet file has no 'lfw' schema metadata, and no metadata defaults give schema_version"),
    ("text in a numeric CSV column", _text_cell,
     "wrong_type", r"column force_n, row 100: 1 value\(s\) are not numbers, the first 'abc' \(CSV line 102\)"),
    ("string column in Parquet", lambda w, d: [_parquet(d, _frame(w).with_columns(pl.col("stroke_m").cast(pl.String)), w.metadata)],
     "wrong_type", r"column stroke_m: has type String, expected float64 numbers"),
    ("sidecar with a wrong type", lambda w, d: [_csv(d, _frame(w), _meta(w, frequency_hz="50"))],
     "wrong_metadata_type", r"frequency_hz in sidecar w\.json must be a number, got str '50'"),
    ("duplicated time stamps", lambda w, d: _time_edit(w, d, "duplicate"),
     "time_not_increasing", r"column time_s, row 200, t=0\.0971\d* s: 1 duplicated time stamp"),
    ("time going back", lambda w, d: _time_edit(w, d, "back"),
     "time_not_increasing", r"row 201.*1 time stamp\(s\) going back"),
    ("non-uniform sampling", lambda w, d: [_csv(d, _frame(w).filter(pl.int_range(pl.len()) != 500), w.metadata)],
     "non_uniform_sampling", r"row 500.*1 of \d+ sample intervals differ from the median 0\.488281 ms by more than 1%.*--resample"),
    ("sample rate below 500 Hz", _decimated,
     "low_sample_rate", r"the sample rate 409\.6 Hz is below the contract's minimum 500 Hz"),
    ("NaN run longer than the repair limit", lambda w, d: [write_weld(_nan_run(w, "force_n", 100), d / "w.parquet")],
     "nan_run", r"column force_n, row 400.*1 NaN run\(s\) longer than the repair limit 20 ms, the longest 100 samples \(48\.83 ms\)"),
    ("pressure below absolute zero", lambda w, d: [write_weld(_spiked(w, "actuator_p1_pa", -2e5), d / "w.parquet")],
     "out_of_range", r"column actuator_p1_pa, row 300.*5 sample\(s\) are below absolute zero \(-101325 Pa gauge\)"),
    ("pressure far above supply", lambda w, d: [write_weld(_scaled(w, "actuator_p2_pa", 10.0), d / "w.parquet")],
     "out_of_range", r"column actuator_p2_pa.*above 1\.5 x the supply pressure \(3e\+07 Pa\)"),
    ("position beyond the stroke", lambda w, d: [write_weld(_scaled(w, "position_m", 1e3), d / "w.parquet")],
     "out_of_range", r"column position_m.*beyond the actuator's stroke \+-0\.0058 m"),
    ("control_mode not 0 or 1", lambda w, d: [write_weld(_spiked(w, "control_mode", 2.0), d / "w.parquet")],
     "bad_value", r"column control_mode, row 300.*are not 0 or 1"),
    ("truncated Parquet", lambda w, d: [_cut(write_weld(w, d / "w.parquet"), 0.6)],
     "corrupt_file", r"cannot be read as Parquet, it is truncated or corrupt"),
    ("truncated CSV", lambda w, d: [_cut(write_weld(w, d / "w.csv"), 0.5)],
     "truncated_file", r"line \d+, row \d+: the last line \(line \d+\) has \d+ of 22 fields: the file is cut off"),
    ("corrupt CSV", lambda w, d: [_csv(d, _frame(w), w.metadata)] and [_garbage(d / "w.csv")],
     "corrupt_file", r"is not UTF-8 text \(bad byte at offset \d+\): corrupt or not a CSV file"),
    ("empty file", lambda w, d: [_empty(d / "w.parquet")],
     "empty_file", r"the file is empty \(0 bytes\)"),
    ("CSV without sidecar", lambda w, d: [_csv(d, _frame(w), None)],
     "missing_sidecar", r"the CSV has no sidecar w\.json, and no metadata defaults give schema_version, weld_id"),
    ("sidecar not JSON", lambda w, d: [_csv(d, _frame(w), None)] and [_sidecar(d / "w.csv", "{weld_id: 1")],
     "bad_sidecar", r"sidecar w\.json is not valid JSON"),
    ("sidecar sample rate disagrees", lambda w, d: [_csv(d, _frame(w), _meta(w, sample_rate_hz=1000.0))],
     "sample_rate_mismatch", r"sample_rate_hz 1000 Hz in sidecar w\.json disagrees with time_s \(2048 Hz\)"),
    ("two files with one weld_id", _two_same_ids,
     "duplicate_weld_id", r"weld_id 'lf60-01-20240506-0001' is also the weld_id of .*a\.parquet"),
    ("weld id with a path", lambda w, d: [_csv(d, _frame(w), _meta(w, weld_id="../etc/passwd"))],
     "unsafe_weld_id", r"weld_id '\.\./etc/passwd' in sidecar w\.json is refused: it contains the path separator '/'"),
    ("weld id with a control character", lambda w, d: [_csv(d, _frame(w), _meta(w, weld_id="w\x07"))],
     "unsafe_weld_id", r"is refused: it contains the control character U\+0007"),
]  # fmt: skip


def _garbage(path: Path) -> Path:
    data = bytearray(path.read_bytes())
    data[5000:5008] = b"\xff\xfe\x00\x81\x82\x83\x84\x85"
    path.write_bytes(bytes(data))
    return path


def _empty(path: Path) -> Path:
    path.write_bytes(b"")
    return path


def _sidecar(csv: Path, text: str) -> Path:
    csv.with_suffix(".json").write_text(text)
    return csv


@pytest.mark.parametrize(
    ("builder", "kind", "pattern"), [b[1:] for b in BAD], ids=[b[0] for b in BAD]
)
def test_bad_input_exits_2_with_its_message(invoke, small, tmp_path, builder, kind, pattern):
    paths = builder(small, tmp_path)
    code, out, err = invoke(["check", *paths])
    assert code == 2, out + err
    assert re.search(pattern, out, re.S), out
    assert "NOT USABLE" in out and f"0 of {len(paths)} file(s) usable" in out
    assert "Traceback" not in out + err
    code, out, _ = invoke(["check", "--json", *paths])
    assert code == 2
    doc = json.loads(out)
    assert doc["usable"] == 0
    for report in doc["files"]:
        assert kind in {p["kind"] for p in report["problems"] if p["severity"] == "error"}
        assert all(p["file"] == report["file"] for p in report["problems"])


def test_every_problem_is_listed_not_only_the_first(invoke, small, tmp_path):
    w = _nan_run(_scaled(small, "position_m", 1e3), "force_n", 100)
    meta = _meta(w, component=None, frequency_hz="50")
    path = _csv(tmp_path, _frame(w).drop("stroke_m"), meta)
    code, out, _ = invoke(["check", "--json", path])
    assert code == 2
    kinds = [p["kind"] for p in json.loads(out)["files"][0]["problems"]]
    for kind in (
        "missing_metadata",
        "wrong_metadata_type",
        "missing_column",
        "out_of_range",
        "nan_run",
    ):
        assert kind in kinds


def test_a_named_pipe_exits_2_saying_what_it_is(invoke, tmp_path, pipes):
    """Before: "no such file or folder" for a pipe that is there."""
    pipes.make(tmp_path / "w.parquet")
    code, out, err = invoke(["check", tmp_path / "w.parquet"])
    assert code == 2 and "Traceback" not in err
    assert "w.parquet is a named pipe (FIFO), not a regular file" in out
    assert "what to do: remove it or export the weld again" in out
    assert pipes.opened == set()


@pytest.mark.parametrize("suffix", ["parquet", "csv"])
def test_conformant_file_is_accepted(invoke, small, tmp_path, suffix):
    path = write_weld(small, tmp_path / f"w.{suffix}")
    code, out, err = invoke(["check", path])
    assert code == 0, out + err
    assert f"ok  {path}: weld lf60-01-20240506-0001, 2663 samples at 2048 Hz, 1.3 s" in out
    assert "1 of 1 file(s) usable" in out


def test_folder_of_conformant_files_with_phases(invoke, tmp_path):
    for i in range(3):
        write_weld(
            make_weld(cycle=CYCLE, weld_id=f"w{i}", seed=i), tmp_path / "welds" / f"w{i}.parquet"
        )
    write_weld(
        make_weld(cycle=CYCLE, weld_id="w3", upset=False), tmp_path / "welds" / "sub" / "w3.csv"
    )
    code, out, _ = invoke(["check", "--phases", tmp_path])
    assert code == 0, out
    assert "4 of 4 file(s) usable" in out
    for name in PHASES:
        assert re.search(rf"^\s+{name}\s+\d+\.\d{{4}} s \.\.\s+\d+\.\d{{4}} s", out, re.M)
    assert (
        "note: upset_m is not recorded: conditioning and burn-off are reported as one phase" in out
    )
    code, out, _ = invoke(["check", "--phases", "--json", tmp_path / "welds" / "w0.parquet"])
    phases = json.loads(out)["files"][0]["phases"]
    assert list(phases["phases"]) == list(PHASES)
    # ramp up starts at the end of the 0.2 s contact, within one period (20 ms)
    assert phases["phases"]["ramp_up"]["start_s"] == pytest.approx(0.2, abs=0.02)
    code, out, _ = invoke(["check", "--json", tmp_path / "welds" / "w0.parquet"])
    assert "phases" not in json.loads(out)["files"][0]


def test_short_nan_runs_are_a_warning_and_repair_fills_them(invoke, small, tmp_path):
    path = write_weld(_nan_run(small, "force_n", 20), tmp_path / "w.parquet")  # 9.8 ms
    code, out, _ = invoke(["check", path])
    assert code == 0 and "warning column force_n, row 400" in out
    assert "none needed: lost samples are left out of validation" in out
    code, out, _ = invoke(["check", "--repair", path])  # a measured output is never filled
    assert code == 0 and "applied on read: repair:max_gap_s=0.02:filled=0" in out
    path = write_weld(_nan_run(small, "forge_force_n", 20), tmp_path / "input.parquet")
    code, out, _ = invoke(["check", path])  # the model needs every sample of its inputs
    assert code == 2 and "column forge_force_n" in out and "run with --repair" in out
    code, out, _ = invoke(["check", "--repair", path])
    assert code == 0 and "applied on read: repair:max_gap_s=0.02:filled=20" in out


def test_repair_fills_the_control_mode_lost_at_the_first_sample(invoke, small, tmp_path):
    """The mode has one neighbour at the weld's start, and a state is known from it (before:
    refused even with --repair; earlier still, silently taken as position control)."""
    assert small.has("control_mode")
    mode = small["control_mode"].copy()
    mode[:2] = np.nan
    path = write_weld(_changed(small, control_mode=mode), tmp_path / "w.parquet")
    code, out, _ = invoke(["check", path])
    assert code == 2 and "column control_mode" in out and "run with --repair" in out
    code, out, _ = invoke(["check", "--repair", path])
    assert code == 0 and "repair:max_gap_s=0.02:filled=2" in out


def test_repair_max_gap(invoke, small, tmp_path):
    path = write_weld(_nan_run(small, "force_n", 60), tmp_path / "w.parquet")  # 29.3 ms
    assert invoke(["check", "--repair", path])[0] == 2
    code, out, _ = invoke(["check", "--repair-max-gap", "0.05", path])  # limit, no repair
    assert code == 0 and "1 short NaN run(s), 60 lost sample(s)" in out
    path = write_weld(_nan_run(small, "forge_force_n", 60), tmp_path / "input.parquet")
    assert invoke(["check", "--repair", path])[0] == 2
    code, out, _ = invoke(["check", "--repair", "--repair-max-gap", "0.05", path])
    assert code == 0 and "repair:max_gap_s=0.05:filled=60" in out


def test_resample_accepts_non_uniform_sampling(invoke, small, tmp_path):
    path = _csv(tmp_path, _frame(small).filter(pl.int_range(pl.len()) != 500), small.metadata)
    assert invoke(["check", path])[0] == 2
    code, out, _ = invoke(["check", "--resample", "2048", path])
    assert code == 0 and "resample:rate_hz=2048" in out


def test_channel_map_and_meta_options(invoke, small, tmp_path):
    frame = (
        _frame(small)
        .with_columns(
            (pl.col(TIME) * 1e3).alias("t [ms]"),
            (pl.col("actuator_p1_pa") * 1e-5).alias("P1 [bar]"),
        )
        .drop(TIME, "actuator_p1_pa")
    )
    path = _csv(tmp_path, frame, None, name="export")
    cmap = tmp_path / "plant.toml"
    cmap.write_text(
        '[time]\ncolumn = "t [ms]"\nunit = "ms"\n\n[channels]\n'
        'actuator_p1_pa = { column = "P1 [bar]", unit = "bar" }\n\n[metadata]\nweld_id = "{stem}"\n'
    )
    meta = [
        f"{k}={small.metadata[k]}"
        for k in (
            "schema_version",
            "component",
            "machine_id",
            "started_at",
            "frequency_hz",
            "amplitude_m",
        )
    ]
    assert invoke(["check", "--channels", cmap, path])[0] == 2
    code, out, _ = invoke(
        ["check", "--channels", cmap, *sum((["--meta", m] for m in meta), []), path]
    )
    assert code == 0, out
    assert "weld export," in out and "channel_map:plant.toml" in out


def test_machine_sheet_sets_the_pressure_range(invoke, small, tmp_path):
    sheet = (Path(__file__).parents[2] / "lfwbatch" / "machine" / "lf60.toml").read_text()
    low = tmp_path / "low-supply.toml"
    low.write_text(
        sheet.replace("supply_pressure = { value = 200e5", "supply_pressure = { value = 50e5")
    )
    path = write_weld(small, tmp_path / "w.parquet")
    assert invoke(["check", path])[0] == 0
    code, out, _ = invoke(["check", "--machine", low, path])
    assert code == 2 and "above 1.5 x the supply pressure (7.5e+06 Pa)" in out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["check", "nowhere.parquet"], "nowhere.parquet: no such file or folder"),
        (["check", "--meta", "colour=red", "."], "unknown metadata key 'colour'"),
        (["check", "--channels", "missing.toml", "."], "cannot read channel map missing.toml"),
        (["check", "--resample", "100", "."], "--resample must be a rate of at least 500 Hz"),
    ],
)
def test_usage_errors_exit_2_without_traceback(invoke, args, message):
    code, out, err = invoke(args)
    assert code == 2
    assert message in err and "Traceback" not in err
