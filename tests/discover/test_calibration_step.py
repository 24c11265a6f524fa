"""Discovery's calibration step reads the recordings as they are (docs/discover.md, step 1)."""

from __future__ import annotations

from pathlib import Path

import lfwbatch.calibrate as calibrate_package
from lfwbatch.discover.run import DiscoverOptions, _calibrate
from lfwbatch.errors import LfwError


def test_the_transducers_calibration_stays_in(monkeypatch, tmp_path: Path):
    seen = {}

    def fake_calibrate(paths, out, options, say):
        seen["options"] = options
        raise LfwError("stop here")  # discovery goes on uncalibrated, with a note

    monkeypatch.setattr(calibrate_package, "calibrate", fake_calibrate)
    notes: list[str] = []
    sheet, calibrated, free = _calibrate(
        ["a.parquet", "b.parquet", "c.parquet"], tmp_path, DiscoverOptions(), print, notes
    )
    assert seen["options"].transducers is False
    assert not calibrated and free == () and notes == ["calibration skipped: stop here"]
