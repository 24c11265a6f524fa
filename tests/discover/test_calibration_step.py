"""Discovery's calibration step reads the recordings as they are (docs/discover.md, step 1)."""

from __future__ import annotations

from pathlib import Path

import lfwbatch.calibrate as calibrate_package
from lfwbatch.discover.run import DiscoverOptions, _calibrate, sheet_calibrated
from lfwbatch.errors import LfwError


def test_the_transducers_calibration_stays_in(monkeypatch, tmp_path: Path):
    seen = {}

    def fake_calibrate(paths, out, options, say):
        seen["options"] = options
        raise LfwError("stop here")  # discovery goes on uncalibrated, with a note

    monkeypatch.setattr(calibrate_package, "calibrate", fake_calibrate)
    notes: list[str] = []
    sheet, calibrated, free, runs = _calibrate(
        ["a.parquet", "b.parquet", "c.parquet"], tmp_path, DiscoverOptions(), print, notes
    )
    assert seen["options"].transducers is False
    assert not calibrated and free == () and notes == ["calibration skipped: stop here"]
    assert runs == 0


def _calibrated_sheet(tmp_path: Path) -> Path:
    """A sheet an earlier ``lfwbatch calibrate`` wrote: bulk modulus, weld friction peak and
    a pre-charge (a component's number, no model parameter) calibrated."""
    from lfwbatch.calibrate.parameters import resolve
    from lfwbatch.calibrate.sheet import Change, write_calibrated
    from lfwbatch.machine import load_machine

    m = load_machine()
    names = ["fluid.bulk_modulus", "weld.mu_max", "components.cap.resonator_precharge_pa"]
    bulk, mu, pre = resolve(m, names, {"cap"})
    changes = [Change(bulk, 0.75e9, (0.74e9, 0.76e9)), Change(mu, 0.6, (0.59, 0.61)),
               Change(pre, 1.9e6, (1.88e6, 1.92e6))]  # fmt: skip
    return write_calibrated(m, changes, 6, "2026-12-24", tmp_path / "cal.toml")


def test_values_an_earlier_calibration_wrote_are_refitted_beside_a_candidate(
    monkeypatch, tmp_path: Path
):
    from types import SimpleNamespace

    sheet = _calibrated_sheet(tmp_path)
    assert sheet_calibrated(str(sheet)) == ("fluid.bulk_modulus", "weld.mu_max")
    assert sheet_calibrated(None) == ()

    def failing(paths, out, options, say):
        raise LfwError("stop here")

    monkeypatch.setattr(calibrate_package, "calibrate", failing)
    opts = DiscoverOptions(machine_path=str(sheet))
    earlier = sheet_calibrated(opts.machine_path)
    got = _calibrate(["a", "b", "c"], tmp_path, opts, print, [], earlier)
    assert got == (str(sheet), False, ("fluid.bulk_modulus", "weld.mu_max"), 0)
    fitted = [SimpleNamespace(name=n, fitted=f) for n, f in
              (("fourth_stage.flow_constant", True), ("fluid.bulk_modulus", True),
               ("components.cap.resonator_precharge_pa", True), ("pilot.delay", False))]  # fmt: skip
    monkeypatch.setattr(
        calibrate_package, "calibrate",
        lambda paths, out, options, say: SimpleNamespace(
            notes=[], written=True, parameters=fitted, welds_fit=("a", "b"), welds_held_out=("c",),
            runs=42, dropped=(),
        ),
    )  # fmt: skip
    own_and_earlier = ("fourth_stage.flow_constant", "fluid.bulk_modulus", "weld.mu_max")
    assert _calibrate(["a", "b", "c"], tmp_path, opts, print, [], earlier)[1:] == (
        True,
        own_and_earlier,
        42,  # the calibration's model runs count among discovery's
    )
    no_calibration = DiscoverOptions(machine_path=str(sheet), calibrate_params=())
    assert _calibrate(["a", "b", "c"], tmp_path, no_calibration, print, [], earlier) == (
        str(sheet),
        False,
        (),
        0,
    )


def test_an_unexplained_offset_names_a_transducer_zero_as_the_other_cause():
    """On a plant the tool had not seen, a pressure transducer's zero error can stay as an
    unexplained offset: right, and the words say what else gives that signature."""
    from lfwbatch.discover.locate import Cell
    from lfwbatch.discover.run import _unexplained_text

    offset = Cell("resonator_p1_pa", "forging", "offset", 0.0049, 0.14, 1e-4, 1e-5, True)
    text = _unexplained_text(offset)
    assert text.startswith("the model's resonator_p1_pa misses an offset error in forging (7 %")
    assert "transducer's zero error" in text
    phase = Cell("servo_drive", "burn_off", "fundamental-phase", 0.01, 0.2, 1e-4, 1e-5, True)
    assert "misses a fundamental-phase error" in _unexplained_text(phase)
    assert "transducer" not in _unexplained_text(phase)


def test_a_weld_the_calibration_screened_out_is_said(monkeypatch, tmp_path: Path):
    """Calibration drops a weld that stands out; discovery goes on with every training weld
    and said nothing of it ("fitted 3 of the 5 training welds and scored the other 1")."""
    from types import SimpleNamespace

    def fake_calibrate(paths, out, options, say):
        return SimpleNamespace(
            notes=(), welds_fit=("a", "b"), welds_held_out=("c",), written=False, runs=9,
            dropped=(("d", "force_n residual RMS in forging is 40 times the median"),),
        )  # fmt: skip

    monkeypatch.setattr(calibrate_package, "calibrate", fake_calibrate)
    notes: list[str] = []
    files = ["a.parquet", "b.parquet", "c.parquet", "d.parquet"]
    _calibrate(files, tmp_path, DiscoverOptions(), print, notes)
    assert notes[0].startswith("calibration fitted 2 of the 4 training welds and scored 1 ")
    assert notes[1].startswith("calibration screened out training weld d as not fault-free: ")
    assert "discovery still uses it" in notes[1]
