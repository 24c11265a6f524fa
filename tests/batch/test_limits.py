"""`lfwbatch limits build/show/remove/rebuild` and `lfwbatch diagnose` on model recordings."""

from __future__ import annotations

import dataclasses
import json
import shutil

import pytest

from lfwbatch.io.recording import write_weld
from tests.cli.conftest import invoke
from tests.modelwelds import model_weld, with_forging_oscillation, write_model_welds


@pytest.fixture(scope="module")
def database(tmp_path_factory):
    root = tmp_path_factory.mktemp("limits")
    write_model_welds(root / "train", 10, seed=1)
    code, stdout, stderr = invoke(
        ["limits", "build", root / "train", "--out", root / "db", "--json"]
    )
    assert code == 0, stderr
    return root, json.loads(stdout)


def test_build_accepts_healthy_welds_and_show_lists_them(database):
    root, built = database
    (comp,) = built["components"]
    assert comp["component"] == "blisk-a" and comp["welds"] >= 8
    code, stdout, _ = invoke(["limits", "show", root / "db", "--json"])
    assert code == 0
    assert json.loads(stdout)["components"]["blisk-a"]["welds"] == comp["welds"]


def test_extending_does_not_count_a_weld_twice(database):
    root, built = database
    code, stdout, _ = invoke(["limits", "build", root / "train", "--out", root / "db", "--json"])
    assert code == 0
    (comp,) = json.loads(stdout)["components"]
    assert comp["added"] == [] and comp["welds"] == built["components"][0]["welds"]


def test_too_few_welds_is_refused_with_how_many_more(tmp_path):
    write_model_welds(tmp_path / "few", 3, seed=2)
    code, _, stderr = invoke(["limits", "build", tmp_path / "few", "--out", tmp_path / "db"])
    assert code == 2
    assert "8 are needed: add 5 more fault-free welds" in stderr


def test_a_component_short_of_welds_is_reported_and_the_others_built(tmp_path):
    """A real archive has a rare component: it is not built, with the reason, in the table
    and the --json, and the others are (before: an error, no report, and the components
    sorted before it written, those after never tried). A mistyped --exclude is said."""
    write_model_welds(tmp_path / "mixed", 8, seed=2)
    for i in range(2):
        w = model_weld(60 + i, seed=2)
        meta = {**w.metadata, "component": "blisk-b", "weld_id": f"{w.weld_id}-b"}
        write_weld(dataclasses.replace(w, metadata=meta), tmp_path / "mixed" / f"b{i}.parquet")
    args = ["limits", "build", tmp_path / "mixed", "--out", tmp_path / "db", "--json"]
    b_id = f"{model_weld(60, seed=2).weld_id}-b"  # a weld of the component not built
    code, stdout, stderr = invoke([*args, "--exclude", "NO-SUCH-WELD", "--exclude", b_id])
    assert code == 2, stderr
    doc = json.loads(stdout)
    by_name = {c["component"]: c for c in doc["components"]}
    assert by_name["blisk-a"]["written"] and by_name["blisk-a"]["welds"] == 8
    assert not by_name["blisk-b"]["written"] and "8 are needed" in by_name["blisk-b"]["reason"]
    assert doc["unmatched"] == ["NO-SUCH-WELD"]
    code, stdout, _ = invoke(["limits", "show", tmp_path / "db", "--json"])
    assert list(json.loads(stdout)["components"]) == ["blisk-a"]
    code, _, stderr = invoke(args[:-1] + ["--exclude", "NO-SUCH-WELD"])
    assert code == 2 and "not built: blisk-b" in stderr and "no such weld: NO-SUCH-WELD" in stderr


def test_diagnose_healthy_and_faulty_welds(database, tmp_path):
    root, _ = database
    healthy = write_weld(model_weld(50, seed=3), tmp_path / "healthy.parquet")
    faulty = write_weld(
        with_forging_oscillation(model_weld(51, seed=3), 3000.0), tmp_path / "faulty.parquet"
    )
    code, stdout, _ = invoke(["diagnose", healthy, "--limits", root / "db", "--json"])
    assert code == 0
    (rec,) = [json.loads(line) for line in stdout.splitlines()]
    assert rec["status"] == "healthy" and rec["fault_detected"] is False
    code, stdout, _ = invoke(
        ["diagnose", healthy, faulty, "--limits", root / "db", "--json",
         "--report", tmp_path / "report.html"]
    )  # fmt: skip
    assert code == 1
    recs = {r["weld_id"]: r for r in map(json.loads, stdout.splitlines())}
    bad = recs[model_weld(51, seed=3).weld_id + "-f"]
    assert bad["status"] == "fault" and "force_n" in bad["tripped"]
    assert bad["first_trip_s"]["force_n"] > 0
    assert set(bad) >= {"weld_id", "component", "status", "fault_detected", "fault_case",
                        "diagnosis", "action", "tripped", "first_trip_s", "spike",
                        "candidates"}  # fmt: skip
    assert (tmp_path / "report.html").exists()


def test_diagnose_of_an_unreadable_file_exits_2_and_says_why(database, tmp_path):
    root, _ = database
    (tmp_path / "bad.parquet").write_bytes(b"junk")
    healthy = write_weld(model_weld(52, seed=3), tmp_path / "ok.parquet")
    code, stdout, _ = invoke(["diagnose", healthy, tmp_path / "bad.parquet", "--limits",
                              root / "db", "--json"])  # fmt: skip
    assert code == 2
    recs = [json.loads(line) for line in stdout.splitlines()]
    failed = [r for r in recs if r["status"] == "failed"]
    assert len(failed) == 1 and "bad.parquet" in failed[0]["error"]


def test_a_refused_weld_whose_metadata_was_read_keeps_its_id(database, tmp_path):
    """A weld the gate refuses (here a component the sheet has no recipe for) is named by
    the id and component its metadata gives (before: null, as for a file never read)."""
    root, _ = database
    w = model_weld(53, seed=3)
    meta = {**w.metadata, "component": "no-such-blisk"}
    path = write_weld(dataclasses.replace(w, metadata=meta), tmp_path / "odd.parquet")
    code, stdout, _ = invoke(["diagnose", path, "--limits", root / "db", "--json"])
    assert code == 2
    (rec,) = [json.loads(line) for line in stdout.splitlines()]
    assert rec["status"] == "failed" and "no-such-blisk" in rec["error"]
    assert rec["weld_id"] == w.weld_id and rec["component"] == "no-such-blisk"


def test_a_weld_of_another_machine_is_not_diagnosed_unless_any_machine(database, tmp_path):
    """Limits are learnt per machine (before: a healthy LF60-2 weld was diagnosed against
    LF60-1's limits, and came out as FC3): the weld is not diagnosed (exit 2), saying what
    to do; --any-machine diagnoses it, with a note; show lists the machines."""
    root, _ = database
    other = model_weld(54, seed=3, machine_id="LF60-2")
    same = model_weld(55, seed=3)
    paths = [write_weld(w, tmp_path / f"{w.weld_id}.parquet") for w in (other, same)]
    code, stdout, _ = invoke(["diagnose", *paths, "--limits", root / "db", "--json"])
    assert code == 2
    recs = {r["weld_id"]: r for r in map(json.loads, stdout.splitlines())}
    assert recs[same.weld_id]["status"] == "healthy"
    refused = recs[other.weld_id]
    assert refused["status"] == "failed" and not refused["fault_detected"]
    assert refused["error"].startswith(
        f"no limits for machine LF60-2 in {root / 'db'} for blisk-a (learnt from LF60-T): "
        "build limits from fault-free welds of LF60-2"
    )
    assert "--any-machine" in refused["error"]
    code, stdout, _ = invoke(
        ["diagnose", paths[0], "--limits", root / "db", "--json", "--any-machine"]
    )
    assert code == 0
    (rec,) = map(json.loads, stdout.splitlines())
    assert rec["status"] == "healthy" and any("--any-machine" in n for n in rec["notes"])
    code, stdout, _ = invoke(["limits", "show", root / "db", "--json"])
    assert json.loads(stdout)["components"]["blisk-a"]["machines"] == ["LF60-T"]
    code, stdout, _ = invoke(["limits", "show", root / "db"])
    assert code == 0 and "LF60-T" in stdout


def test_a_database_written_before_machines_were_kept_diagnoses_any_machine(database, tmp_path):
    root, _ = database
    db = tmp_path / "old-db"
    shutil.copytree(root / "db", db, ignore=shutil.ignore_patterns("model-cache"))
    manifest = json.loads((db / "manifest.json").read_text())
    entry = manifest["components"]["blisk-a"]
    del entry["machines"]
    for w in entry["welds"]:
        del w["machine_id"]
    (db / "manifest.json").write_text(json.dumps(manifest))
    path = write_weld(model_weld(56, seed=3, machine_id="LF60-2"), tmp_path / "w.parquet")
    code, stdout, _ = invoke(["diagnose", path, "--limits", db, "--json"])
    assert code == 0
    (rec,) = map(json.loads, stdout.splitlines())
    assert rec["status"] == "healthy" and rec["notes"] == []
    code, stdout, _ = invoke(["limits", "show", db])
    assert code == 0 and "unknown" in stdout


def test_a_remove_below_the_weld_count_needed_warns(database, tmp_path):
    root, built = database
    db = tmp_path / "db"
    shutil.copytree(root / "db", db)
    code, _, stderr = invoke(["limits", "remove", db, *built["components"][0]["added"][:3]])
    welds = built["components"][0]["welds"] - 3
    assert code == 0 and f"blisk-a now has {welds} accepted welds, 8 are needed" in stderr


def test_remove_takes_a_weld_out(database):
    root, built = database
    weld_id = built["components"][0]["added"][0]
    code, stdout, _ = invoke(["limits", "remove", root / "db", weld_id])  # component found
    assert code == 0 and weld_id in stdout
    code, stdout, _ = invoke(["limits", "show", root / "db", "--json"])
    assert (
        json.loads(stdout)["components"]["blisk-a"]["welds"] == built["components"][0]["welds"] - 1
    )


def test_a_missing_database_is_one_error_for_the_batch(tmp_path):
    write_model_welds(tmp_path / "w", 2, seed=4)
    code, stdout, stderr = invoke(["diagnose", tmp_path / "w", "--limits", tmp_path / "nope"])
    assert code == 2
    assert stderr.count("no limits database") == 1 and stdout == ""
    (tmp_path / "README.txt").write_text("not a database")
    code, _, stderr = invoke(["diagnose", tmp_path / "w", "--limits", tmp_path / "README.txt"])
    assert code == 2 and "README.txt is a file, not a limits database" in stderr


def test_diagnose_off_a_terminal_prints_whole_ids_and_paths(database, tmp_path):
    """Like `lfwbatch diagnose ... | cat`: stdout is not a terminal, so the table is
    tab-separated and nothing is cut at 80 columns."""
    root, _ = database
    long_id = "LF60-1-20240319-31415926-blisk-a-blade-17-production-reweld-after-trial"
    folder = tmp_path / ("a-folder-name-long-enough-to-push-any-path-past-eighty-columns" * 2)
    weld = model_weld(53, seed=3, weld_id=long_id)
    path = write_weld(weld, folder / f"{long_id}.parquet")
    code, stdout, stderr = invoke(["diagnose", path, "--limits", root / "db"])
    assert code == 0, stderr
    lines = stdout.splitlines()
    assert lines[:2] == ["# diagnose", "weld\tstatus\tfault\tdiagnosis\taction"]
    cells = lines[2].split("\t")
    assert cells[0] == long_id and cells[1] == "healthy" and len(cells) == 5
    assert "…" not in stdout and "│" not in stdout
    report = tmp_path / "r.html"
    code, stdout, stderr = invoke(["diagnose", path, "--limits", root / "db", "--json",
                                   "--report", report])  # fmt: skip
    (rec,) = [json.loads(line) for line in stdout.splitlines()]
    assert rec["source"] == str(path) and rec["weld_id"] == long_id
    assert f"report: {report}" in stderr.splitlines()  # one whole line
    # margin to the limits per signal, for trending: the peak ratio and when it happened
    force = rec["signals"]["force_n"]
    assert 0 < force["peak_ratio"] < 1 and 0 <= force["peak_time_s"] <= weld.time_s[-1]
    assert set(rec["signals"]) >= {"position_m", "force_n", "actuator_p1_pa"}


def test_the_welds_frequency_and_recorded_rate_are_kept(database):
    """What diagnose checks a weld's recipe and recording against (lfwbatch.api)."""
    root, _ = database
    manifest = json.loads((root / "db" / "manifest.json").read_text())
    welds = manifest["components"]["blisk-a"]["welds"]
    assert all(w["recorded_rate_hz"] == 2048 for w in welds)
    assert all(45 < w["frequency_hz"] < 55 for w in welds)
