"""A pressure column in bar labelled Pa is refused by the gate, naming the column and the fix."""

from __future__ import annotations

from lfwbatch.io.check import check_file
from lfwbatch.io.recording import write_weld
from lfwbatch.io.weld import Weld


def test_pressures_in_bar_are_refused_and_pascals_accepted(tmp_path, weld):
    assert check_file(write_weld(weld, tmp_path / "pa.parquet")).usable
    channels = dict(weld.channels, actuator_p1_pa=weld["actuator_p1_pa"] / 1e5)
    in_bar = Weld(weld.time_s, channels, weld.metadata, weld.sample_rate_hz)
    report = check_file(write_weld(in_bar, tmp_path / "bar.parquet"))
    (problem,) = [p for p in report.problems if p.kind == "unit_suspect"]
    assert not report.usable and problem.is_error
    assert "actuator_p1_pa" in problem.location() and "bar" in problem.fix
