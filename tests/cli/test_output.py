"""Output for terminals, cron logs and scripts: tables, progress and stage lines."""

from __future__ import annotations

import io
import json

import pytest
from rich.console import Console

import lfwbatch.nightly.run as nightly_run
from lfwbatch.cli import common, progress
from lfwbatch.cli.output import Cell, print_table
from tests.cli.conftest import invoke

LONG_ID = "LF60-1-20240319-31415926-a-weld-id-long-enough-to-pass-eighty-columns-alone"
LONG_PATH = "/data/" + "a-long-folder-name/" * 6 + "report.html"


def test_off_a_terminal_a_table_is_tab_separated_and_never_cut():
    buf = io.StringIO()
    console = Console(file=buf, width=80)  # not a terminal: what cron and pipes get
    print_table(("weld", "status", "wall [s]"), [(LONG_ID, Cell("fault", "red"), LONG_PATH)],
                title="diagnose", console=console)  # fmt: skip
    assert buf.getvalue().splitlines() == [
        "# diagnose",
        "weld\tstatus\twall [s]",
        f"{LONG_ID}\tfault\t{LONG_PATH}",
    ]


def test_a_cell_stays_on_its_line_and_markup_is_text():
    buf = io.StringIO()
    print_table(("a", "b"), [("x\ty\nz", "[red]no[/]")], console=Console(file=buf))
    assert buf.getvalue().splitlines()[1] == "x y z\t[red]no[/]"


def test_on_a_terminal_a_long_cell_folds_but_is_never_shortened():
    buf = io.StringIO()
    console = Console(file=buf, width=60, force_terminal=True, color_system=None)
    print_table(("weld", "status"), [(LONG_ID, "ok")], console=console)
    text = buf.getvalue()
    assert "…" not in text
    first_column = [line.split("│")[1].strip() for line in text.splitlines() if "│" in line]
    assert len(first_column) > 1 and "".join(first_column) == LONG_ID  # folded, whole


def test_a_row_of_the_wrong_length_is_refused():
    with pytest.raises(ValueError, match="2 cells for 3 columns"):
        print_table(("a", "b", "c"), [("1", "2")], console=Console(file=io.StringIO()))


def test_console_lines_are_never_wrapped_off_a_terminal(capsys):
    common.out.print(f"report: {LONG_PATH}", highlight=False)
    assert capsys.readouterr().out == f"report: {LONG_PATH}\n"


@pytest.fixture
def terminal(monkeypatch):
    """stderr as a terminal: progress and stage lines on; returns what they printed."""
    buf = io.StringIO()
    console = Console(file=buf, width=120, force_terminal=True, color_system=None)
    monkeypatch.setattr(progress, "err", console)
    monkeypatch.setattr(progress, "progress_enabled", lambda: True)
    return buf


def test_progress_advances_one_weld_at_a_time_on_a_terminal(terminal):
    with progress.weld_progress(3, "validate") as advance:
        advance({"weld_id": "W-1"})
        advance({"weld_id": "W-2"})
        advance({"weld_id": LONG_ID[:30]})
    text = terminal.getvalue()
    assert "validate" in text and "3/3 welds" in text and LONG_ID[:30] in text
    progress.stage("writing the fault report r.html")
    assert terminal.getvalue().endswith("> writing the fault report r.html ...\n")


def test_no_progress_or_stage_line_off_a_terminal(capsys):
    assert not common.progress_enabled()  # pytest's stderr is not a terminal
    with progress.weld_progress(2, "diagnose") as advance:
        advance({"weld_id": "W-1"})
    progress.stage("writing the report")
    assert capsys.readouterr() == ("", "")


def test_on_a_terminal_a_header_keeps_its_unit_in_brackets():
    # "[s]" is rich markup for strike-through: read as markup it would vanish
    buf = io.StringIO()
    console = Console(file=buf, width=80, force_terminal=True, color_system=None)
    print_table(("wall [s]", "latest [l/min]"), [("1", "2")], title="runs [SI]", console=console)
    text = buf.getvalue()
    assert "wall [s]" in text and "latest [l/min]" in text and "runs [SI]" in text


def test_the_calibration_table_keeps_every_name_and_reason_whole():
    from lfwbatch.calibrate.run import ParameterResult
    from lfwbatch.cli.calibrate import PARAMETER_COLUMNS, parameter_rows

    name = "components.blisk-a.resonator_precharge_pa"
    why = "not identifiable from these welds: " + "a reason long enough to wrap " * 4
    params = [
        ParameterResult(name, "", 1.57e6, 1.316e6, (1.31e6, 1.32e6), "Pa", True, "", 1e5, 1e7),
        ParameterResult("pilot.delay", "", 1e-4, 1.15e-4, (1.1e-4, 1.2e-4), "s", False, why,
                        5e-5, 2e-4, ("pilot.flow_constant",)),
        ParameterResult("weld.mu_floor", "", 0.3, 0.3, None, "1", False, why, 0.1, 0.6),
    ]  # fmt: skip
    buf = io.StringIO()
    print_table(PARAMETER_COLUMNS, parameter_rows(params), console=Console(file=buf, width=80))
    lines = buf.getvalue().splitlines()
    assert lines[0].split("\t") == list(PARAMETER_COLUMNS)
    assert lines[1].split("\t")[:1] + lines[1].split("\t")[-2:] == [name, "yes", ""]
    assert lines[2].split("\t")[-2:] == ["stand-in", why]
    assert lines[2].split("\t")[3].endswith(" given pilot.flow_constant at the prior")
    assert lines[3].split("\t")[3:6] == ["–", "1", "no"]


def test_an_internal_error_under_json_is_one_error_document(tmp_path, monkeypatch):
    """A script reading --json gets one object even when the tool itself failed."""

    def broken(state_dir):
        raise RuntimeError("boom")

    monkeypatch.setattr(nightly_run, "status", broken)
    code, out, err = invoke(["nightly", "--status", "--state", tmp_path, "--json"])
    assert code == 2 and "internal error" in err
    assert json.loads(out) == {"error": "internal error: RuntimeError: boom", "exit_code": 2}


def test_a_mistyped_option_under_json_is_one_error_document():
    """A script's typo (--limit for --limits) gets the usage on stderr and one object on
    stdout, as every other bad input under --json (a new user found only the usage)."""
    code, out, err = invoke(["diagnose", "w.parquet", "--limit", "db", "--json"])
    assert code == 2 and "No such option: --limit" in err
    assert json.loads(out) == {
        "error": "No such option: --limit (Possible options: --limits, --meta)",
        "exit_code": 2,
    }
