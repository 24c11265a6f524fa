"""The ``lfwbatch discover`` command's contract: exit codes, JSON, files written."""

from __future__ import annotations

import dataclasses
import json

import numpy as np

from lfwbatch.io.recording import read_weld, write_weld
from tests.cli.conftest import invoke


def test_json_report_and_sheet_on_effect_free_welds(nominal, tmp_path):
    out = tmp_path / "found"
    code, stdout, stderr = invoke(
        [
            "discover",
            *nominal,
            "--out",
            out,
            "--json",
            "--no-calibrate",
            "--candidates",
            "supply-pressure-drop,sensor-offset",
        ]  # fmt: skip
    )
    assert code == 0, stderr
    doc = json.loads(stdout)
    assert doc["findings"] == []
    assert (out / "machine.toml").exists()
    page = (out / "discover.html").read_text()
    assert "Missing-physics discovery" in page and "<script src=" not in page


def test_bad_input_exits_2_naming_the_file(nominal, tmp_path):
    bad = tmp_path / "broken.csv"
    bad.write_text("time_s,position_m\n0,oops\n")
    code, _, stderr = invoke(["discover", *nominal, bad, "--out", tmp_path / "o"])
    assert code == 2
    assert "broken.csv" in stderr


def test_too_few_welds_exits_2(nominal, tmp_path):
    code, _, stderr = invoke(["discover", nominal[0], "--out", tmp_path / "o"])
    assert code == 2
    assert "at least 3 welds" in stderr


def test_a_lost_sample_burst_is_repaired_on_request(nominal, tmp_path):
    """A 30 ms NaN run is refused with "raise --repair-max-gap"; discover takes the option."""
    weld = read_weld(nominal[0])
    p1 = weld.channels["actuator_p1_pa"].copy()
    p1[1000 : 1000 + int(0.03 * weld.sample_rate_hz)] = np.nan
    gap = write_weld(
        dataclasses.replace(weld, channels={**weld.channels, "actuator_p1_pa": p1}),
        tmp_path / "gap.parquet",
    )
    args = ["discover", gap, *nominal[1:], "--out", tmp_path / "o", "--no-calibrate",
            "--candidates", "sensor-offset"]  # fmt: skip
    code, _, stderr = invoke(args)
    assert code == 2 and "--repair-max-gap" in stderr
    code, _, stderr = invoke([*args, "--repair", "--repair-max-gap", "0.05"])
    assert code == 0, stderr


def test_a_copy_is_used_once_and_a_clashing_weld_id_exits_2(nominal, tmp_path):
    """A byte-identical copy was a second weld: the same weld trained on and held out; two
    files of one weld id with other content were both used."""
    from lfwbatch.discover.run import DiscoverOptions, split_welds

    copy = tmp_path / "copy.parquet"
    copy.write_bytes(nominal[0].read_bytes())
    notes: list[str] = []
    train, held = split_welds(sorted(str(p) for p in [*nominal, copy]), DiscoverOptions(), notes)
    assert sorted(r.path for r in [*train, *held]) == sorted(str(p) for p in nominal)
    assert notes == [f"duplicate: {copy}: byte-identical copy of {nominal[0]}; it is "
                     "processed once, as that file"]  # fmt: skip
    weld = read_weld(nominal[1])
    clash = write_weld(
        dataclasses.replace(
            weld, metadata={**weld.metadata, "weld_id": read_weld(nominal[0]).weld_id}
        ),
        tmp_path / "clash.parquet",
    )
    code, _, stderr = invoke(["discover", *nominal, clash, "--out", tmp_path / "o"])
    assert code == 2 and f"{clash}: recording {clash} has 1 problem(s)" in stderr
    assert "is also the weld_id of" in stderr


def test_an_out_that_is_a_file_exits_2_naming_it(nominal, tmp_path):
    """It was an internal error (FileExistsError)."""
    (tmp_path / "file").write_text("x")
    code, _, stderr = invoke(["discover", *nominal, "--out", tmp_path / "file", "--no-calibrate"])
    assert code == 2 and "internal error" not in stderr
    assert f"--out: {tmp_path / 'file'} is a file, not a folder" in stderr


def test_jobs_0_exits_2_as_in_every_command(nominal, tmp_path):
    code, _, stderr = invoke(["discover", *nominal, "--out", tmp_path / "o", "--jobs", "0"])
    assert code == 2 and "--jobs must be 1 or more (or -1 for every core), got 0" in stderr


def test_welds_of_two_machines_exit_2(nominal, tmp_path):
    """Discovery writes one machine's sheet; on welds of two its calibration was skipped
    and the machines' difference reported as an unexplained mismatch."""
    weld = read_weld(nominal[0])
    other = write_weld(
        dataclasses.replace(
            weld, metadata={**weld.metadata, "machine_id": "LF60-9", "weld_id": "other"}
        ),
        tmp_path / "other.parquet",
    )
    code, _, stderr = invoke(["discover", *nominal, other, "--out", tmp_path / "o"])
    assert code == 2 and f"LF60-9: 1 weld(s) ({other})" in stderr
    assert "Fix: discover the welds of each machine_id on their own" in stderr
