"""``lfwbatch synth``: --list, a written archive that checks clean, bad input exits 2."""

from __future__ import annotations

from lfwbatch.synth.cases import CASES


def test_list_shows_a_line_per_case(invoke):
    code, out, _ = invoke(["synth", "--list"])
    assert code == 0
    lines = [line.split()[0] for line in out.strip().splitlines()]
    assert lines == list(CASES)


def test_synth_writes_csv_welds_that_check_clean(invoke, tmp_path):
    code, out, err = invoke(["synth", tmp_path, "--case", "fc4", "--n", "1", "--format", "csv",
                             "--component", "plate", "--seed", "4"])  # fmt: skip
    assert code == 0, err
    assert "wrote 1 weld(s)" in out
    csv = list((tmp_path / "welds").glob("*.csv"))
    assert len(csv) == 1 and csv[0].with_suffix(".json").exists()
    code, out, err = invoke(["check", tmp_path / "welds"])
    assert code == 0, out + err


def test_unknown_component_exits_2(invoke, tmp_path):
    code, _, err = invoke(["synth", tmp_path, "--case", "nominal", "--component", "blisk-z"])
    assert code == 2
    assert "unknown component 'blisk-z'" in err


def test_missing_case_exits_2(invoke, tmp_path):
    code, _, err = invoke(["synth", tmp_path])
    assert code == 2
    assert "--case" in err
