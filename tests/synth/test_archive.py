"""The archive: contract-conformant files, byte-identical for a seed and any --jobs, truth
kept apart and never leaking into the welds; cases, wear trend and the command line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from lfwbatch.channels import (
    ALL_CHANNELS,
    OPTIONAL_METADATA,
    REQUIRED_METADATA,
    SYNTH_GENERATOR,
    TIME,
)
from lfwbatch.errors import LfwError
from lfwbatch.io.check import check_paths
from lfwbatch.io.recording import read_weld
from lfwbatch.synth.archive import synthesize
from lfwbatch.synth.cases import CASES, case_specs
from lfwbatch.synth.effects import EFFECTS, EP_NAMES
from lfwbatch.synth.faults import FAULTS, plan_faults
from lfwbatch.synth.variation import machine_spread, plan_weld
from tests.synth.conftest import SHORT

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def _files(root: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()
    }


@pytest.fixture(scope="module")
def mixed(tmp_path_factory, machine):
    """A short mixed archive (effects and faults across components), written twice."""
    root = tmp_path_factory.mktemp("mixed")
    kw = dict(n=6, seed=11, duration_scale=SHORT)
    synthesize(root / "a", "mixed", machine, jobs=1, **kw)
    synthesize(root / "b", "mixed", machine, jobs=2, **kw)
    return root


def test_every_file_passes_check(mixed):
    reports = check_paths([mixed / "a" / "welds"])
    assert len(reports) == 6
    for report in reports:
        assert report.usable, [p.message for p in report.problems]
        assert not report.problems, [p.message for p in report.problems]


def test_same_seed_same_bytes_for_any_jobs(mixed):
    a, b = _files(mixed / "a"), _files(mixed / "b")
    assert a.keys() == b.keys()
    assert all(a[k] == b[k] for k in a)


def test_the_mixed_case_holds_effects_faults_and_components(mixed):
    case = json.loads((mixed / "a" / "truth" / "case.json").read_text())
    welds = case["welds"]
    assert len({w["component"] for w in welds}) >= 3
    assert any(w["effects"] for w in welds)
    assert any(w["faults"] for w in welds)


def test_weld_files_carry_only_the_contract(mixed):
    for path in (mixed / "a" / "welds").glob("*.parquet"):
        table = pq.read_table(path)
        assert set(table.column_names) <= {TIME, *ALL_CHANNELS}
        keys = set(table.schema.metadata) - {b"ARROW:schema"}
        assert keys == {b"lfw"}
        md = json.loads(table.schema.metadata[b"lfw"])
        assert set(md) <= set(REQUIRED_METADATA) | set(OPTIONAL_METADATA)
        assert md["generator"] == SYNTH_GENERATOR  # reports say their figures are synthetic


def test_truth_never_leaks_into_the_welds(mixed):
    names = {*CASES, *EFFECTS, *FAULTS, *EP_NAMES, "truth", "fault", "effect", "wear", "nominal"}
    names |= {n.replace("-", "_") for n in names}
    for path in (mixed / "a" / "welds").iterdir():
        assert not any(n in path.name.lower() for n in names if len(n) > 2), path.name
        weld = read_weld(path)
        text = json.dumps(weld.metadata).lower()
        assert not any(f'"{n}' in text or f"-{n}-" in text for n in names), text
    truth_stems = {p.stem for p in (mixed / "a" / "truth").glob("*.json")} - {"case"}
    assert truth_stems == {p.stem for p in (mixed / "a" / "welds").glob("*.parquet")}


def test_truth_records_phases_effects_and_faults(mixed):
    for path in (mixed / "a" / "truth").glob("*.json"):
        if path.stem == "case":
            continue
        truth = json.loads(path.read_text())
        phases = truth["phases"]
        assert list(phases) == [
            "contact",
            "ramp_up",
            "conditioning",
            "burn_off",
            "ramp_down",
            "forging",
        ]
        for fault in truth["faults"]:
            assert fault["name"] in FAULTS
            assert 0.0 <= fault["onset_s"] <= fault["end_s"] <= phases["forging"][1]
        for effect in truth["effects"]:
            assert set(effect["parameters"]) <= set(EP_NAMES)


def test_burn_off_ends_on_upset(mixed, machine):
    for path in (mixed / "a" / "truth").glob("*.json"):
        if path.stem == "case":
            continue
        truth = json.loads(path.read_text())
        weld = read_weld(mixed / "a" / truth["file"])
        end = truth["phases"]["burn_off"][1]
        at_end = np.interp(end, weld.time_s, weld["upset_m"])
        target = machine.component(truth["component"]).burnoff_m
        assert abs(at_end - target) <= 5 * machine.sensors.noise_upset + 0.02 * target  # tolerance


def test_durations_vary_from_weld_to_weld(machine):
    cap = machine.component("cap")
    specs = case_specs("nominal", machine, n=4, seed=3, component="cap")
    durations = [plan_weld(machine, cap, s.streams()[0]).set_points.duration_s for s in specs]
    assert min(durations) < max(durations) - 0.05  # tolerance: 50 ms apart at least


def test_fc3_grows_over_successive_welds(machine):
    specs = case_specs("fc3", machine, n=4, seed=1)
    magnitudes = [s.faults[0][1] for s in specs]
    assert magnitudes[0] == pytest.approx(0.5)  # tolerance: exact up to rounding
    assert all(b > a for a, b in zip(magnitudes[:-1], magnitudes[1:], strict=True))


def test_a_machine_keeps_its_spread_across_seeds(machine):
    a = machine_spread(machine, "LF60-7")
    b = machine_spread(machine, "LF60-7")
    c = machine_spread(machine, "LF60-8")
    assert a.parameter_factors == b.parameter_factors
    assert a.parameter_factors != c.parameter_factors


def test_unknown_case_is_refused_with_the_valid_names(machine):
    with pytest.raises(LfwError, match="unknown case 'fc9'.*nominal"):
        case_specs("fc9", machine)


def test_wear_trend_mismatch_grows_and_names_the_unstable_weld(tmp_path, machine):
    report = synthesize(tmp_path, "wear-trend", machine, n=5, seed=2, duration_scale=0.6,
                        blades_per_blisk=2)  # fmt: skip
    case = json.loads(report.case_truth.read_text())
    mismatch = []
    for w in case["welds"]:
        truth = json.loads((tmp_path / "truth" / (Path(w["file"]).stem + ".json")).read_text())
        mismatch.append(truth["observed"]["flow_mismatch_rms_m3_s"])
    assert all(b > a for a, b in zip(mismatch[:-1], mismatch[1:], strict=True))
    index = case["instability"]["instability_weld_index"]
    assert index is not None and 0 < index < 5
    assert case["instability"]["instability_weld_id"] == case["welds"][index]["weld_id"]
    serials = [read_weld(tmp_path / w["file"]).metadata["blisk_serial"] for w in case["welds"]]
    assert serials[0] == serials[1] != serials[2]


def test_fault_onset_moves_the_start_within_its_window():
    phases = {"ramp_up": (0.5, 0.8), "ramp_down": (3.0, 3.2), "forging": (3.2, 5.0)}
    t = np.arange(0, 5.0, 1 / 8192)
    rng = np.random.default_rng(0)
    planned = plan_faults({"fc1": (1.0, 1.25), "fc3": (1.0, 0.1)}, "blisk-a", phases, t, rng)
    onsets = {f["name"]: f["onset_s"] for f in planned.truth}
    assert onsets == {"fc1": 1.25, "fc3": 3.2}  # fc3 acts in forging only: clipped to it
    assert np.all(planned.supply_delta_pa[t < 1.25] == 0.0)
    assert np.min(planned.supply_delta_pa) < -10e5  # tolerance: most of the 15 bar dip
    with pytest.raises(LfwError, match="past the end of fc1's window"):  # a weld with no fault
        plan_faults({"fc1": (1.0, 100.0)}, "blisk-a", phases, t, rng)
