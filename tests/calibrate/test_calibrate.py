"""Calibration end to end on a short moved-plant archive, and its bad inputs (exit 2)."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from lfwbatch.batch.simulate import SimulateOptions
from lfwbatch.calibrate import CalibrateOptions
from lfwbatch.calibrate.evaluate import model_at, prepared
from lfwbatch.calibrate.run import screen_welds
from lfwbatch.calibrate.sheet import dump_raw
from lfwbatch.errors import LfwError
from lfwbatch.machine import load_machine
from lfwbatch.sim.run import simulate_weld
from lfwbatch.sim.value import model_from_machine
from tests.calibrate.conftest import FITTED, SHORT
from tests.cli.conftest import invoke


@pytest.fixture(scope="module")
def fitted(moved, tmp_path_factory):
    """``lfwbatch calibrate ... --json --report`` on the moved archive: (json, sheet, html)."""
    files, _, prior = moved
    folder = tmp_path_factory.mktemp("cal")
    out, html = folder / "calibrated.toml", folder / "fit.html"
    code, stdout, err = invoke([
        "calibrate", *files, "--machine", prior, "--out", out, "--params", ",".join(FITTED),
        "--held-out", "1", "--json", "--report", html,
    ])  # fmt: skip
    assert code == 0, err
    return json.loads(stdout), out, html


def test_moved_parameters_are_recovered_and_held_out_welds_improve(moved, fitted):
    _, truth, prior = moved
    doc, _, _ = fitted
    assert set(doc) == {"parameters", "nrmse_before", "nrmse_after", "welds_fit",
                        "welds_held_out", "written", "welds_dropped",
                        "files_duplicate"}  # fmt: skip
    assert doc["welds_dropped"] == []  # every weld of the archive is fault-free
    by_name = {p["name"]: p for p in doc["parameters"]}
    assert set(by_name) == set(FITTED)
    for name in FITTED:
        p = by_name[name]
        assert set(p) == {"name", "prior", "value", "ci95", "unit", "identifiable", "reason",
                          "stands_in_for", "trades_with"}  # fmt: skip
        assert p["stands_in_for"] == [] and p["trades_with"] == []
        assert abs(p["prior"] / truth[name] - 1.0) >= 0.09  # the case moved it 10-30 %
        assert p["identifiable"], p["reason"]
        assert abs(p["value"] / truth[name] - 1.0) < 0.05, (name, p["value"], truth[name])
        assert p["ci95"][0] < p["value"] < p["ci95"][1]
    assert by_name[FITTED[1]]["prior"] == load_machine(prior).fourth_stage.flow_constant
    assert by_name[FITTED[0]]["unit"] == "Pa"
    assert doc["written"]
    for signal in ("force_n", "resonator_p1_pa", "valve_a_spool_m"):
        assert doc["nrmse_after"][signal] < 0.5 * doc["nrmse_before"][signal], signal
    assert len(doc["welds_fit"]) == 3 and len(doc["welds_held_out"]) == 1


def test_report_shows_the_fit_offline(fitted):
    _, _, html = fitted
    text = html.read_text()
    # prior -> value, correlation heat map, NRMSE before/after, held-out overlay
    assert text.count("data:image/png;base64,") == 4
    assert "fourth_stage.flow_constant" in text and "Held-out NRMSE" in text
    assert "http://" not in text and "https://" not in text


def test_written_sheet_keeps_every_key_and_round_trips_through_machine(moved, fitted, tmp_path):
    files, _, prior = moved
    doc, out, _ = fitted
    raw_in = tomllib.loads(Path(prior).read_text())
    raw_out = tomllib.loads(out.read_text())
    for section, table in raw_in.items():
        assert set(table) <= set(raw_out[section]), section
    calibrated = load_machine(out)
    flow = raw_out["fourth_stage"]["flow_constant"]
    assert flow["source"].startswith("calibrated from 3 welds on ")
    assert flow["ci95"][0] < flow["value"] < flow["ci95"][1]
    assert "ci95" in raw_out["components"]["blisk-a"]
    values = {p["name"]: p["value"] for p in doc["parameters"] if p["identifiable"]}
    assert calibrated.fourth_stage.flow_constant == values[FITTED[1]]
    assert calibrated.component("blisk-a").resonator_precharge_pa == values[FITTED[0]]
    # the sheet on disk gives the run calibration scored (same numbers, same model)
    options = SimulateOptions(machine_path=str(prior))
    prep = prepared(str(files[-1]), options)
    in_memory = model_at(prep.weld, load_machine(prior), values, options, prep.forging_start_s)
    from_disk = simulate_weld(
        prep.weld, model_from_machine(calibrated), forging_start_s=prep.forging_start_s
    )
    np.testing.assert_array_equal(in_memory.channels["force_n"], from_disk.channels["force_n"])
    code, _, err = invoke(["simulate", files[0], "--out", tmp_path, "--machine", out])
    assert code == 0, err


def test_unknown_parameter_names_exit_2_before_any_simulation(moved):
    files, _, prior = moved
    code, _, err = invoke(["calibrate", *files, "--out", "x.toml", "--machine", prior,
                           "--params", "fluid.bulk_modulus,fluid.nope,weld.mu_maxx,"
                           "+terms.sensor-gain.gain"])  # fmt: skip
    assert code == 2
    assert "unknown parameter(s) fluid.nope, weld.mu_maxx, terms.sensor-gain.gain" in err
    assert "terms.ID.key (terms.sensor-gain.position_gain); +NAME adds NAME" in err


@pytest.mark.parametrize("given", [",", "", "+"])
def test_params_that_name_nothing_exit_2_before_any_simulation(moved, given):
    files, _, prior = moved
    code, _, err = invoke(["calibrate", *files, "--out", "x.toml", "--params", given])
    assert code == 2 and "names no parameter" in err and "internal error" not in err


def test_too_few_welds_exit_2(moved):
    files, _, prior = moved
    code, _, err = invoke(["calibrate", *files[:2], "--out", "x.toml", "--machine", prior])
    assert code == 2
    assert "at least 3 fault-free welds" in err and "got 2" in err


def test_a_weld_that_fails_at_the_prior_exits_2_naming_it(moved, tmp_path):
    files, _, prior = moved
    broken = tmp_path / "broken.toml"
    # chambers start above three times the supply pressure: every run stops at once
    sheet = load_machine(prior).with_values({"actuator.starting_pressure": 7e7})
    broken.write_text(dump_raw(sheet.raw))
    code, _, err = invoke(["calibrate", *files, "--out", tmp_path / "c.toml", "--machine", broken])
    assert code == 2
    assert "cannot be used" in err and "fails at the prior sheet" in err
    assert str(files[0]) in err


def test_an_unwritable_out_exits_2_before_any_simulation(moved, tmp_path, monkeypatch):
    """--out (or --report) in a folder that cannot be written failed only after the fit,
    minutes later, with "cannot create folder"."""
    import lfwbatch.calibrate.run as run

    def never(*_args, **_kwargs):
        raise AssertionError("screened before the output was checked")

    monkeypatch.setattr(run, "screen_welds", never)
    files, _, prior = moved
    (tmp_path / "file").write_text("x")
    for args in (["--out", tmp_path / "file" / "c.toml"], ["--out", tmp_path],
                 ["--out", tmp_path / "c.toml", "--report", tmp_path / "file" / "r.html"]):  # fmt: skip
        code, _, err = invoke(["calibrate", *files, "--machine", prior, *args])
        assert code == 2, err
        assert "internal error" not in err and ("--out: " in err or "--report: " in err)


def test_a_faulty_weld_is_screened_out_with_its_reason(with_fault):
    nominal, faulty = with_fault
    say = []
    options = CalibrateOptions()
    accepted, dropped = screen_welds([str(p) for p in [*nominal, faulty]], options, say.append)
    assert accepted == sorted(str(p) for p in nominal)
    assert len(dropped) == 1 and "times the median" in dropped[0][1]
    assert str(faulty) in dropped[0][1]
    with pytest.raises(LfwError, match="only 2 fault-free weld"):
        screen_welds([str(p) for p in [*nominal[:2], faulty]], options, say.append)


def test_an_error_after_screening_names_the_welds_it_dropped(with_fault, tmp_path):
    """Too few welds left, or a --held-out too large for those left, stopped the command
    before the dropped welds were printed: "for 3 welds" of 4 given, none named."""
    from lfwbatch.calibrate import calibrate

    nominal, faulty = with_fault
    with pytest.raises(LfwError) as caught:
        screen_welds([str(p) for p in [*nominal[:2], faulty]], CalibrateOptions(), print)
    assert "screening dropped 1 weld(s) as not fault-free: " in str(caught.value)
    assert str(faulty) in str(caught.value)
    with pytest.raises(LfwError) as caught:
        calibrate([*nominal, faulty], tmp_path / "c.toml", CalibrateOptions(held_out=3))
    text = str(caught.value)
    assert text.startswith("--held-out must be between 1 and 2 for 3 welds, got 3 (screening ")
    assert str(faulty) in text


def test_a_weld_at_another_rate_is_screened_on_the_others_rate(tmp_path):
    """Screening compares residual statistics whose spread per sample depends on the rate:
    a healthy weld recorded at twice the rate was dropped as "not fault-free" (servo-drive
    spike detector 12 x the median) where limits build and diagnose decimate it and find it
    healthy. It is now decimated onto the others' rate first."""
    from lfwbatch.calibrate import CalibrateOptions
    from lfwbatch.calibrate.run import screen_welds
    from lfwbatch.io.recording import read_weld, write_weld
    from lfwbatch.io.repair import resample_weld
    from lfwbatch.synth.archive import synthesize

    report = synthesize(
        tmp_path, "nominal", n=4, seed=11, component="blisk-a", duration_scale=SHORT
    )
    files = [str(w.weld_path) for w in report.welds]
    fast = write_weld(resample_weld(read_weld(files[0]), 4096.0), tmp_path / "fast.parquet")
    paths = [*files[1:], str(fast)]
    accepted, dropped = screen_welds(paths, CalibrateOptions(simulate=SimulateOptions()), print)
    assert dropped == [] and sorted(accepted) == sorted(paths)


def test_a_weld_at_a_rate_no_whole_multiple_of_the_others_is_named_not_dropped(tmp_path):
    """A healthy weld at 5 kHz among 2048 Hz welds cannot be decimated onto their rate;
    screened at its own rate it was dropped as "not fault-free" (servo-drive spike detector
    79 x the median). It is now a weld that cannot be used, named with both rates."""
    from lfwbatch.io.recording import read_weld, write_weld
    from lfwbatch.io.repair import resample_weld
    from lfwbatch.synth.archive import synthesize

    report = synthesize(
        tmp_path, "nominal", n=4, seed=11, component="blisk-a", duration_scale=SHORT
    )
    files = [str(w.weld_path) for w in report.welds]
    odd = write_weld(resample_weld(read_weld(files[0]), 5000.0), tmp_path / "odd.parquet")
    options = CalibrateOptions(simulate=SimulateOptions())
    with pytest.raises(LfwError, match="cannot be used") as caught:
        screen_welds([*files[1:], str(odd)], options, print)
    assert f"{odd}: recorded at 5000 Hz, no whole multiple of the 2048 Hz" in str(caught.value)


def test_a_byte_identical_copy_is_screened_once_and_said(with_fault, tmp_path):
    """A copy of a weld was a weld that "cannot be used" (exit 2) while its message said it
    is processed once; it now is, and the copy is reported."""
    nominal, _ = with_fault
    copy = tmp_path / "copy.parquet"
    copy.write_bytes(Path(nominal[0]).read_bytes())
    copies: list[tuple[str, str]] = []
    paths = [str(p) for p in [*nominal, copy]]
    accepted, dropped = screen_welds(paths, CalibrateOptions(), print, copies)
    assert sorted(accepted) == sorted(str(p) for p in nominal) and dropped == []
    assert copies == [(str(copy), f"byte-identical copy of {nominal[0]}; it is processed "
                       "once, as that file")]  # fmt: skip


def test_welds_of_two_machines_exit_2_naming_the_fewer(with_fault, tmp_path):
    """A sheet describes one welder; screened together, two fault-free welds of LF60-2 among
    three of LF60-1 were dropped as "not fault-free" (servo drive 28 x the median)."""
    import dataclasses

    from lfwbatch.io.recording import read_weld, write_weld

    nominal, _ = with_fault
    weld = read_weld(nominal[0])
    other = write_weld(
        dataclasses.replace(
            weld, metadata={**weld.metadata, "machine_id": "LF60-9", "weld_id": "other"}
        ),
        tmp_path / "other.parquet",
    )
    with pytest.raises(LfwError) as caught:
        screen_welds([*(str(p) for p in nominal), str(other)], CalibrateOptions(), print)
    assert str(caught.value) == (
        f"the welds are of 2 machines (LF60-1: 3 weld(s); LF60-9: 1 weld(s) ({other})): a "
        "calibrated sheet describes one welder. Fix: calibrate the welds of each machine_id "
        "on their own"
    )


def test_the_fits_after_the_first_see_the_accelerometers_full_band(moved, tmp_path):
    """The first fit's residual is every fit weld's low bands; the later fits' also their
    accelerometer bands above the low-pass (what the evaluator computed, not what it said)."""
    from lfwbatch.calibrate import calibrate

    files, _, prior = moved
    sim = SimulateOptions(machine_path=str(prior))
    options = CalibrateOptions(sim, params=FITTED, held_out=1)
    result = calibrate(files, tmp_path / "cal.toml", options)
    plans = [prepared(str(f), sim).plan for f in files]
    fit = [p for p in plans if p.weld_id in result.welds_fit]
    assert len(result.fits) >= 2
    assert len(result.fits[0].residual) == sum(p.size() for p in fit)
    for later in result.fits[1:]:
        assert len(later.residual) == sum(p.size(True) for p in fit) > sum(p.size() for p in fit)
