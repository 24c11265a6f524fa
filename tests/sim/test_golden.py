"""The packaged sheet's model gives the outputs recorded before the model became a value."""

from __future__ import annotations

import json

from .data.make_golden import OUT, runs


def test_packaged_sheet_outputs_are_bit_identical_to_the_recorded_ones():
    want = json.loads(OUT.read_text())
    got = runs()
    for run in ("setpoint", "trace"):
        assert set(got[run]) == set(want[run]), run
        for name, rec in want[run].items():
            assert got[run][name]["samples"] == rec["samples"], (run, name)
            assert got[run][name]["sha256"] == rec["sha256"], (run, name)
