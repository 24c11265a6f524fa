"""The usability gate every command shares: metadata cross-checks, unknown components,
two-sample recordings, dead sensors, duplicates and CSV dialects (files written by the
tests)."""

from __future__ import annotations

import dataclasses
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from lfwbatch.errors import RecordingError
from lfwbatch.io.channel_map import load_channel_map
from lfwbatch.io.check import check_paths
from lfwbatch.io.crosscheck import oscillation_frequency
from lfwbatch.io.duplicates import find_duplicates
from lfwbatch.io.gate import inspect_weld, read_usable
from lfwbatch.io.options import ReadOptions
from lfwbatch.io.recording import write_weld
from tests.weldfactory import make_weld


def _with_meta(weld, **changes):
    return dataclasses.replace(weld, metadata={**weld.metadata, **changes})


def test_interpolated_crossings_measure_the_frequency_to_a_tenth_of_a_percent():
    t = np.arange(0, 3.0, 1 / 2048)
    for f in (50.0, 50.15516654, 61.3):
        x = 1e-3 * np.sin(2 * np.pi * f * t + 0.3) + 2e-4  # an offset, like a position
        assert oscillation_frequency(x, t, (0.1, 2.9)) == pytest.approx(f, rel=1e-3)
    assert oscillation_frequency(np.ones_like(t), t, (0.1, 2.9)) is None


@pytest.mark.parametrize("given", [60.0, 500.0, 5.0])
def test_a_wrong_frequency_is_a_warning_and_the_measured_one_is_used(tmp_path, given):
    path = write_weld(_with_meta(make_weld(), frequency_hz=given), tmp_path / "w.parquet")
    found = inspect_weld(path)
    assert found.usable
    (problem,) = [p for p in found.problems.items if p.kind == "metadata_mismatch"]
    assert problem.severity == "warning" and problem.where == "metadata frequency_hz"
    assert f"frequency_hz {given:g} Hz disagrees" in problem.message
    assert "50 Hz from command_position_m" in problem.message
    assert found.weld.metadata["frequency_hz"] == pytest.approx(50.0, rel=1e-3)
    assert any(p.startswith("metadata:frequency_hz=") for p in found.weld.processing)


def test_an_amplitude_in_mm_is_a_warning_and_the_measured_one_is_used(tmp_path):
    path = write_weld(_with_meta(make_weld(), amplitude_m=1.5), tmp_path / "w.parquet")
    found = inspect_weld(path)
    assert found.usable
    assert [p.where for p in found.problems.items if p.kind == "metadata_mismatch"] == [
        "metadata amplitude_m"
    ]
    assert found.weld.metadata["amplitude_m"] == pytest.approx(1.5e-3, rel=0.02)


def test_right_set_points_are_left_alone(tmp_path):
    path = write_weld(make_weld(), tmp_path / "w.parquet")
    found = inspect_weld(path)
    assert found.usable and not found.problems.items
    assert found.weld.metadata["frequency_hz"] == 50.0


def _first_samples(weld, n):
    channels = {k: v[:n] for k, v in weld.channels.items()}
    return dataclasses.replace(weld, time_s=weld.time_s[:n], channels=channels)


def _dead(weld, name):
    """``weld`` with channel ``name`` stuck at 0 (a disconnected sensor)."""
    return dataclasses.replace(weld, channels={**weld.channels, name: 0.0 * weld[name]})


@pytest.mark.parametrize(
    ("weld", "kind", "text"),
    [
        (_with_meta(make_weld(), component="blisk-z"), "unknown_component",
         "component 'blisk-z' is not a recipe of the machine sheet"),
        (_first_samples(make_weld(), 2), "phases", "the weld-cycle phases cannot be found"),
        (_dead(make_weld(), "valve_b_spool_m"), "flat_channel",
         "column valve_b_spool_m: holds one value (0) for the whole weld"),
    ],
    ids=["unknown component", "two samples", "dead sensor"],
)  # fmt: skip
def test_check_and_the_batch_reader_refuse_alike(tmp_path, weld, kind, text):
    path = write_weld(weld, tmp_path / "w.parquet")
    (report,) = check_paths([path])
    assert not report.usable and kind in report.kinds()
    with pytest.raises(RecordingError) as caught:
        read_usable(path)
    for problem in report.errors:  # the same message, word for word
        assert problem.text(with_file=False) in str(caught.value)
    assert text in str(caught.value)


def test_copies_are_warnings_and_clashing_ids_errors_for_those_files_only(tmp_path):
    a = write_weld(make_weld(seed=1), tmp_path / "a.parquet")
    (tmp_path / "copy").mkdir()
    copy = shutil.copy(a, tmp_path / "copy" / "a.parquet")
    b1 = write_weld(make_weld(seed=2, weld_id="w-b"), tmp_path / "b1.parquet")
    b2 = write_weld(make_weld(seed=3, weld_id="w-b"), tmp_path / "b2.csv")
    c = write_weld(make_weld(seed=4, weld_id="w-c"), tmp_path / "c.parquet")
    dups = find_duplicates([a, b1, b2, c, copy])
    assert dups.copies == {str(copy): str(a)}
    assert dups.clashes == {str(b1): (str(b2),), str(b2): (str(b1),)}
    reports = {r.path: r for r in check_paths([tmp_path])}
    assert reports[str(a)].usable and reports[str(c)].usable
    assert reports[str(copy)].usable
    assert [p.kind for p in reports[str(copy)].warnings] == ["duplicate_file"]
    assert f"byte-identical copy of {a}" in reports[str(copy)].warnings[0].message
    for mine, other in ((b1, b2), (b2, b1)):
        assert "duplicate_weld_id" in reports[str(mine)].kinds()
        assert str(other) in reports[str(mine)].errors[-1].message
    b1_copy = shutil.copy(b1, tmp_path / "copy" / "b1.parquet")  # a copy of a refused file
    report = {r.path: r for r in check_paths([tmp_path])}[str(b1_copy)]
    assert not report.usable and "duplicate_weld_id" in report.kinds()
    assert f"byte-identical copy of {b1}, whose weld_id 'w-b'" in report.errors[-1].message


def test_two_unreadable_files_are_not_copies_of_each_other(tmp_path, monkeypatch):
    """Nothing is known of an unreadable file's bytes (before, every unreadable file had one
    digest, so the second of two was called a copy of the first, and processed "as it")."""
    import lfwbatch.io.duplicates as duplicates

    a = write_weld(make_weld(seed=1, weld_id="w-a"), tmp_path / "a.parquet")
    b = write_weld(make_weld(seed=2, weld_id="w-b"), tmp_path / "b.parquet")
    ok = write_weld(make_weld(seed=3, weld_id="w-c"), tmp_path / "c.parquet")
    read = duplicates.read_regular

    def denied(path):
        if Path(path) != ok:
            raise PermissionError(13, "Permission denied", str(path))
        return read(path)

    monkeypatch.setattr(duplicates, "read_regular", denied)
    dups = find_duplicates([a, b, ok])
    assert dups.copies == {} and dups.problem(str(b)) is None


def _european_csv(tmp_path, weld):
    path = write_weld(weld, tmp_path / "w.csv")
    lines = path.read_text().splitlines()
    path.write_text("\n".join(line.replace(",", ";").replace(".", ",") for line in lines) + "\n")
    return path


def test_a_semicolon_decimal_comma_csv_is_named_with_the_channel_map_keys(tmp_path):
    path = _european_csv(tmp_path, make_weld())
    (report,) = check_paths([path])
    assert [p.kind for p in report.errors] == ["csv_dialect"]  # one problem, not 17
    problem = report.errors[0]
    assert "separated by semicolons (';'), not commas" in problem.message
    assert "decimal comma" in problem.message
    assert "[csv] table: separator = ';', decimal = ','" in problem.fix
    cmap = tmp_path / "map.toml"
    cmap.write_text('[csv]\nseparator = ";"\ndecimal = ","\n')
    options = ReadOptions(channel_map=load_channel_map(cmap))
    weld = read_usable(path, options)
    np.testing.assert_allclose(weld["position_m"], make_weld()["position_m"], rtol=1e-12)
    cmap.write_text('[csv]\nseparator = ";"\n')  # the decimal mark forgotten: still named
    (report,) = check_paths([path], ReadOptions(channel_map=load_channel_map(cmap)))
    assert [p.kind for p in report.errors] == ["csv_dialect"]
    assert "decimal = ','" in report.errors[0].fix and "separated" not in report.errors[0].message


def _cut(weld, end_s):
    keep = weld.time_s < end_s
    return dataclasses.replace(
        weld, time_s=weld.time_s[keep], channels={k: v[keep] for k, v in weld.channels.items()}
    )


def test_a_recording_that_stops_before_the_forging_hold_is_refused(tmp_path):
    """Cut in burn-off, a weld has nothing of the hold where the forging faults show: it
    was reported healthy. Cut in the hold, it is usable."""
    weld = make_weld()  # forging 4.0-6.0 s, the blisk-a recipe's 2 s
    found = inspect_weld(write_weld(_cut(weld, 3.0), tmp_path / "burn_off.parquet"))
    assert not found.usable
    assert [p.kind for p in found.problems.errors] == ["incomplete_weld"]
    assert "stops in burn_off" in found.problems.errors[0].message
    found = inspect_weld(write_weld(_cut(weld, 4.02), tmp_path / "ramp_down.parquet"))
    assert [p.kind for p in found.problems.errors] == ["incomplete_weld"]
    assert inspect_weld(write_weld(_cut(weld, 4.9), tmp_path / "most.parquet")).problems.items == []


def test_a_name_that_is_not_utf8_and_a_file_without_permission_say_so(tmp_path, monkeypatch):
    """Neither is a corrupt file: the name or the permission is the problem, and what to do
    differs (rename it; give read access)."""
    good = write_weld(make_weld(), tmp_path / "w.parquet")
    latin1 = os.path.join(os.fsencode(tmp_path), b"Schwei\xdfung.parquet")
    shutil.copy(good, latin1)
    (report,) = check_paths([os.fsdecode(latin1)])
    assert [p.kind for p in report.errors] == ["bad_file_name"]
    assert report.path.endswith("Schwei\\xdfung.parquet")  # printable, valid UTF-8

    def refused(self, *args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(Path, "stat", refused)
    problems = inspect_weld(good).problems
    assert [p.kind for p in problems.items] == ["unreadable_file"]
    assert "read access" in problems.items[0].fix


def test_named_pipes_are_refused_unopened(tmp_path, pipes):
    """A named pipe called like a weld file, or as a CSV's sidecar, is refused with what it
    is, never opened (opening one waits for a writer: before, ``check`` hung on the sidecar
    and called the pipe itself "no such file" or left it out of a folder)."""
    write_weld(make_weld(), tmp_path / "ok.parquet")
    pipes.make(tmp_path / "pipe.parquet")
    csv = write_weld(make_weld(), tmp_path / "side.csv")
    csv.with_suffix(".json").unlink()
    pipes.make(csv.with_suffix(".json"))
    reports = {Path(r.path).name: r for r in check_paths([tmp_path])}
    assert reports["ok.parquet"].usable
    (pipe,) = reports["pipe.parquet"].errors
    assert pipe.kind == "not_a_file"
    assert pipe.message.startswith("pipe.parquet is a named pipe (FIFO), not a regular file")
    assert pipe.fix == "remove it or export the weld again"
    side = reports["side.csv"].errors[0]
    assert side.kind == "bad_sidecar" and side.message.startswith("sidecar side.json is a named")
    (alone,) = check_paths([tmp_path / "pipe.parquet"])
    assert [p.kind for p in alone.errors] == ["not_a_file"]
    assert pipes.opened == set()


def _scaled(weld, name, factor):
    return dataclasses.replace(weld, channels={**weld.channels, name: factor * weld[name]})


@pytest.mark.parametrize(
    ("channel", "factor", "kind", "text"),
    [
        ("force_n", 1e-3, "unit_suspect", "the column looks like kN, not N"),
        ("resonator_load_n", 1e-3, "unit_suspect", "the column looks like kN, not N"),
        ("valve_a_spool_m", 1e3, "out_of_range", "beyond the 4th-stage spool's end stops"),
        ("resonator_x1_m", 1e3, "out_of_range", "the nitrogen piston's travel"),
        ("upset_m", 1e3, "out_of_range", "beyond any burn-off"),
    ],
    ids=["force in kN", "resonator load in kN", "spool in mm", "nitrogen piston in mm",
         "upset in mm"],
)  # fmt: skip
def test_a_force_in_kn_or_a_position_in_mm_is_refused(tmp_path, channel, factor, kind, text):
    """A new user's export: force in kN, the spools, nitrogen pistons or upset in mm passed
    check, and diagnose then said "Stop welding" (only the stroke and the pressures were
    range-checked)."""
    weld = make_weld()
    (report,) = check_paths([write_weld(_scaled(weld, channel, factor), tmp_path / "w.parquet")])
    assert [p.kind for p in report.errors] == [kind]
    assert report.errors[0].where == f"column {channel}" and text in report.errors[0].message
