"""The ``lfwbatch discover`` command's contract: exit codes, JSON, files written."""

from __future__ import annotations

import json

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
