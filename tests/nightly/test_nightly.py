"""`lfwbatch nightly`: incremental, every file accounted for, safe to kill and run again."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from urllib.parse import unquote

import numpy as np
import polars as pl
import pytest

from lfwbatch.errors import LfwError
from lfwbatch.io.lock import folder_lock
from lfwbatch.io.recording import write_weld
from lfwbatch.io.weld import Weld
from lfwbatch.nightly.ledger import MAX_ATTEMPTS, Ledger
from lfwbatch.report.pages import page_names, pages_folder
from tests.cli.conftest import invoke
from tests.modelwelds import model_weld, with_forging_oscillation, write_model_welds

ROOT = Path(__file__).resolve().parents[2]


def nightly(archive: Path, state: Path, *extra) -> tuple[int, dict]:
    code, stdout, stderr = invoke(["nightly", archive, "--state", state, "--json", *extra])
    assert "Traceback" not in stderr
    return code, (json.loads(stdout) if code == 0 else {"stderr": stderr})


def status(state: Path) -> dict:
    code, stdout, _ = invoke(["nightly", "--status", "--state", state, "--json"])
    assert code == 0
    return json.loads(stdout)


def results(state: Path, table: str) -> pl.DataFrame:
    files = sorted(str(p) for p in (state / "results" / table).rglob("*.parquet"))
    frame = pl.read_parquet(files, hive_partitioning=False)
    return frame.sort(*[c for c in ("weld_id", "signal", "phase") if c in frame.columns])


@pytest.fixture(scope="module")
def archive(tmp_path_factory) -> Path:
    """Three healthy model welds, a corrupt file, a truncated one and one in bar, not Pa."""
    root = tmp_path_factory.mktemp("archive")
    write_model_welds(root, 3, seed=7)
    (root / "corrupt.parquet").write_bytes(b"PAR1 this is not parquet")
    good = (root / "weld07000.parquet").read_bytes()
    (root / "truncated.parquet").write_bytes(good[: len(good) // 2])
    w = model_weld(5, seed=7, weld_id="LF60-T_20261201_bar")
    bar = dict(w.channels)
    for name in ("actuator_p1_pa", "actuator_p2_pa", "resonator_p1_pa", "resonator_p2_pa"):
        bar[name] = bar[name] / 1e5
    write_weld(Weld(w.time_s, bar, w.metadata, w.sample_rate_hz), root / "in_bar.parquet")
    return root


def test_every_file_ends_in_one_state_and_an_unchanged_archive_is_not_reread(archive, tmp_path):
    state = tmp_path / "state"
    code, run = nightly(archive, state)
    assert code == 0, run
    doc = status(state)
    by_name = {Path(f["path"]).name: f for f in doc["files"]}
    assert len(by_name) == 6 and doc["counts"] == {"processed": 3, "quarantined": 3, "failed": 0}
    for name in ("corrupt.parquet", "truncated.parquet", "in_bar.parquet"):
        assert by_name[name]["state"] == "quarantined" and by_name[name]["reason"], name
    assert "actuator_p1_pa" in by_name["in_bar.parquet"]["reason"]
    assert "still being copied" in by_name["truncated.parquet"]["reason"]  # not only "corrupt"
    assert "still being copied" not in by_name["in_bar.parquet"]["reason"]
    assert all(len(f["sha256"]) == 64 for f in doc["files"])
    assert doc["last_run"]["files"] == 6
    page = (state / "index.html").stat().st_mtime_ns
    code, again = nightly(archive, state)
    assert code == 0 and again["unchanged"] == 6 and again["new"] == 0
    assert sum(again["done"].values()) == 0
    assert status(state)["last_run"]["unchanged"] == 6  # the run is recorded
    # and the page says which run it follows (a supervisor read the last night's as this one's)
    text = (state / "index.html").read_text()
    assert (state / "index.html").stat().st_mtime_ns != page
    assert status(state)["last_run"]["started_at"] in text
    assert "Faults found (0)" in text or "the last run read 0 new files" in text
    # 3 welds: no healthy baseline, so no verdict on the valves (not a green "ok")
    assert '<span class="badge failed">no forecast yet</span>' in text


#: Runs the CLI, then names the heavy modules it imported (a night with nothing new
#: must not pay for the model's and scipy's imports: issue 14's target of < 5 s).
HEAVY_PROBE = """
import json, sys
from lfwbatch.cli import _register, app, common
_register()
common.run(app)
heavy = ("scipy", "numba", "lfwbatch.sim", "lfwbatch.limits", "lfwbatch.api", "matplotlib",
         "lfwbatch.batch.predict")  # the valve-wear prediction's fit
print(json.dumps([m for m in heavy if m in sys.modules]), file=sys.stderr)
"""


def probed_night(archive: Path, state: Path, *extra: str) -> tuple[dict, list[str]]:
    """(the run's --json, the heavy modules its process imported) of a fresh process."""
    args = ["nightly", str(archive), "--state", str(state), "--json", *extra]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    done = subprocess.run(
        [sys.executable, "-c", HEAVY_PROBE, *args], cwd=ROOT, env=env, capture_output=True,
        text=True, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout), json.loads(done.stderr.strip().splitlines()[-1])


def test_a_night_with_nothing_new_imports_neither_the_model_nor_scipy(archive, tmp_path):
    """Nor matplotlib: its morning page (written every night) draws its drift plot as SVG
    itself, the same plot as the night before's, since no weld changed it."""
    state = tmp_path / "state"
    assert nightly(archive, state)[0] == 0
    page = (state / "index.html").read_text()
    run, heavy = probed_night(archive, state)
    assert run["unchanged"] == 6 and heavy == []
    drift = page.split('id="drift"')[1].split("</section>")[0]
    assert drift in (state / "index.html").read_text()  # the same plot


def test_with_workers_the_main_process_imports_neither_the_model_nor_scipy(archive, tmp_path):
    """With --jobs 2 the workers load the model (the check that it loads) and make the
    prediction: the process that hashes the archive, keeps the ledger and writes the page
    (drift plot included) pays for none of it, and its page is one process's."""
    run, heavy = probed_night(archive, tmp_path / "state", "--jobs", "2")
    assert run["done"]["processed"] == 3 and heavy == []
    assert nightly(archive, tmp_path / "one")[0] == 0
    for name in ("prediction.json", "index.html"):
        two, one = ((tmp_path / s / name).read_text() for s in ("state", "one"))
        if name == "index.html":  # the same plot and the same machines; the run's times differ
            two, one = (t.split('id="drift"')[1].split("</section>")[0] for t in (two, one))
            assert "data:image/svg+xml;base64," in two
        assert two == one


def test_a_cluster_night_makes_its_prediction_and_page_here(tmp_path):
    """On a dask night the prediction and the page are made in this process, which never
    calls the cluster for them (before: through the dask backend without its scheduler,
    so every dask night ended with exit 2 and no page)."""
    (tmp_path / "archive").mkdir()
    state = tmp_path / "state"
    dask = ("--backend", "dask", "--scheduler", "tcp://127.0.0.1:1")  # nothing listens
    code, run = nightly(tmp_path / "archive", state, *dask)
    assert code == 0, run
    assert (state / "index.html").exists() and (state / "prediction.json").exists()


def test_two_workers_started_early_give_the_results_of_one_process(archive, tmp_path, monkeypatch):
    """With --jobs 2 the workers start while the archive is hashed; the results are one
    process's, and a night with no changed file starts none."""
    import lfwbatch.nightly.run as nightly_run

    started = []
    start = nightly_run.start_workers
    monkeypatch.setattr(nightly_run, "start_workers", lambda *a: started.append(a[:2]) or start(*a))
    assert nightly(archive, tmp_path / "one")[0] == 0
    code, run = nightly(archive, tmp_path / "two", "--jobs", "2")
    assert code == 0 and run["done"]["processed"] == 3, run
    assert started == [(1, "loky"), (2, "loky")]
    assert status(tmp_path / "one")["counts"] == status(tmp_path / "two")["counts"]
    assert results(tmp_path / "one", "validation").equals(results(tmp_path / "two", "validation"))
    code, run = nightly(archive, tmp_path / "two", "--jobs", "2")
    assert code == 0 and run["unchanged"] == 6 and len(started) == 2


def test_copies_edits_and_fixed_files(archive, tmp_path):
    work = tmp_path / "archive"
    shutil.copytree(archive, work)
    state = tmp_path / "state"
    nightly(work, state)
    before = results(state, "validation")
    shutil.copy(work / "weld07000.parquet", work / "renamed_copy.parquet")
    write_weld(model_weld(9, seed=7), work / "truncated.parquet")  # the site fixes a file
    code, run = nightly(work, state)
    assert code == 0 and run["copies"] == 1 and run["new"] == 1
    doc = {Path(f["path"]).name: f for f in status(state)["files"]}
    assert doc["renamed_copy.parquet"]["state"] == "processed"
    assert "same content as" in doc["renamed_copy.parquet"]["reason"]
    assert doc["truncated.parquet"]["state"] == "processed"
    whole = status(state)  # files are counted as files, welds as welds
    assert whole["welds"] == whole["counts"]["processed"] - 1
    assert "the other processed files are copies" in (state / "index.html").read_text()
    after = results(state, "validation")
    assert after["weld_id"].n_unique() == before["weld_id"].n_unique() + 1  # the copy: once
    (work / "weld07000.parquet").unlink()  # the original leaves: the copy names no gone file
    code, run = nightly(work, state)
    assert code == 0 and run["done"] == {"processed": 0, "quarantined": 0, "failed": 0}
    doc = {Path(f["path"]).name: f for f in status(state)["files"]}
    assert doc["renamed_copy.parquet"] == {**doc["renamed_copy.parquet"], "state": "processed",
                                           "reason": ""}  # fmt: skip


def test_a_refused_file_is_read_again_when_the_run_reads_otherwise(tmp_path):
    """A 30 ms lost-sample burst is quarantined; the next night with --repair takes it, and
    the night after, with the same options, does not read it again."""
    work = tmp_path / "archive"
    work.mkdir()
    w = model_weld(3, seed=7)
    p1 = w.channels["actuator_p1_pa"].copy()
    p1[1000 : 1000 + int(0.03 * w.sample_rate_hz)] = np.nan
    write_weld(Weld(w.time_s, {**w.channels, "actuator_p1_pa": p1}, w.metadata,
                    w.sample_rate_hz), work / "gap.parquet")  # fmt: skip
    state = tmp_path / "state"
    code, run = nightly(work, state)
    assert code == 0 and run["done"]["quarantined"] == 1
    (entry,) = status(state)["files"]
    assert entry["state"] == "quarantined" and "--repair-max-gap" in entry["reason"]
    code, run = nightly(work, state)  # the same options: still refused, not read again
    assert code == 0 and run["unchanged"] == 1 and run["new"] == 0
    code, run = nightly(work, state, "--repair", "--repair-max-gap", "0.05")
    assert code == 0 and run["done"]["processed"] == 1, run
    code, run = nightly(work, state, "--repair", "--repair-max-gap", "0.05")
    assert code == 0 and run["unchanged"] == 1 and run["new"] == 0
    assert status(state)["counts"]["processed"] == 1


def test_one_weld_id_in_two_files_is_counted_once(archive, tmp_path):
    work = tmp_path / "archive"
    work.mkdir()
    write_weld(model_weld(0, seed=7), work / "a.parquet")
    other = model_weld(0, seed=8, weld_id=model_weld(0, seed=7).weld_id)  # other noise
    write_weld(other, work / "b.parquet")
    state = tmp_path / "state"
    nightly(work, state)
    doc = {Path(f["path"]).name: f for f in status(state)["files"]}
    assert doc["a.parquet"]["state"] == "processed"
    assert doc["b.parquet"]["state"] == "quarantined"
    assert doc["b.parquet"]["reason"].startswith("duplicate_weld_id")
    assert results(state, "validation")["weld_id"].n_unique() == 1
    one_weld = results(state, "validation").height
    (work / "a.parquet").unlink()  # the wrong file is removed: b is processed next night
    nightly(work, state)
    doc = {Path(f["path"]).name: f for f in status(state)["files"]}
    assert set(doc) == {"b.parquet"} and doc["b.parquet"]["state"] == "processed"
    assert results(state, "validation").height == one_weld  # b's rows, a's gone
    assert results(state, "flow").height == 1


def test_a_file_edited_in_place_replaces_its_old_results(archive, tmp_path):
    """A re-export under the same name and weld id is the weld's new content: processed
    that night (not a duplicate of itself), its old content's results gone."""
    work = tmp_path / "archive"
    shutil.copytree(archive, work)
    state = tmp_path / "state"
    nightly(work, state)
    before = results(state, "validation")
    edited = model_weld(0, seed=8, weld_id=model_weld(0, seed=7).weld_id)  # other noise
    write_weld(edited, work / "weld07000.parquet")
    code, run = nightly(work, state)
    assert code == 0 and run["new"] == 1 and run["done"]["processed"] == 1, run
    doc = {Path(f["path"]).name: f for f in status(state)["files"]}
    assert doc["weld07000.parquet"]["state"] == "processed", doc["weld07000.parquet"]
    after = results(state, "validation")
    assert after.height == before.height and after["weld_id"].n_unique() == 3
    assert results(state, "flow")["weld_id"].sort().to_list() == sorted(before["weld_id"].unique())
    assert not after.equals(before)  # the new content's rows


def test_relative_and_absolute_spellings_are_one_archive(archive, tmp_path, monkeypatch):
    """A run by hand with relative paths and one from cron with absolute paths (another
    working folder) see one archive: nothing is new or a copy the second time."""
    shutil.copytree(archive, tmp_path / "archive")
    monkeypatch.chdir(tmp_path)
    code, first = nightly(Path("archive"), Path("state"))
    assert code == 0
    monkeypatch.chdir(ROOT)
    code, run = nightly(tmp_path / "archive", tmp_path / "state")
    assert code == 0 and run["unchanged"] == first["files"] and run["copies"] == 0, run
    paths = [f["path"] for f in status(tmp_path / "state")["files"]]
    assert all(Path(p).is_absolute() for p in paths)


def test_an_emptied_archive_is_refused_and_its_ledger_kept(archive, tmp_path):
    """An archive that holds no file where the ledger knows some (an unmounted share) is
    exit 2 with nothing changed; the files back, the night finds them unchanged."""
    work, away = tmp_path / "archive", tmp_path / "away"
    shutil.copytree(archive, work)
    state = tmp_path / "state"
    code, first = nightly(work, state)
    counts = status(state)["counts"]
    work.rename(away)
    work.mkdir()
    code, run = nightly(work, state)
    assert code == 2 and "is the archive mounted" in run["stderr"]
    assert status(state)["counts"] == counts
    work.rmdir()
    away.rename(work)
    code, run = nightly(work, state)
    assert code == 0 and run["unchanged"] == first["files"]


def test_status_of_a_folder_no_run_used_and_learn_without_limits_are_exit_2(archive, tmp_path):
    code, out, err = invoke(["nightly", "--status", "--state", tmp_path / "typo", "--json"])
    assert code == 2 and "no nightly state" in err and "Traceback" not in err
    doc = json.loads(out)  # a script reading stdout gets the error too
    assert doc["exit_code"] == 2 and "no nightly state" in doc["error"]
    code, _, err = invoke(["nightly", archive / "weld07000.parquet", "--state", tmp_path / "s"])
    assert code == 2 and "is a file" in err
    code, _, err = invoke(["nightly", archive, "--state", tmp_path / "s", "--learn"])
    assert code == 2 and "--limits" in err
    for bad in (["nightly", tmp_path / "no-archive", "--state", tmp_path / "s"],
                ["nightly", archive, "--state", tmp_path / "s", "--machine", tmp_path / "no.toml"]):  # fmt: skip
        code, _, err = invoke(bad)
        assert code == 2 and "Traceback" not in err
        assert not (tmp_path / "s").exists()  # bad input leaves no state folder behind


def test_a_second_run_exits_75_and_a_dead_owner_does_not_block(archive, tmp_path):
    state = tmp_path / "state"
    with folder_lock(state):
        code, out = nightly(archive, state)
    assert code == 75 and "locked by" in out["stderr"]
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    lock = state / ".lfwbatch.lock"
    lock.write_text(json.dumps({"pid": dead.pid, "host": os.uname().nodename, "started_at": ""}))
    code, _ = nightly(archive, state)
    assert code == 0 and not lock.exists()
    if Path("/proc/stat").exists():  # a crash left the lock; its pid went to a later process
        later = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
        doc = {
            "pid": later.pid,
            "host": os.uname().nodename,
            "started_at": "2026-01-01T02:30:00+00:00",
        }
        lock.write_text(json.dumps(doc))
        try:
            code, _ = nightly(archive, state)
        finally:
            later.kill()
            later.wait()
        assert code == 0 and not lock.exists()


def test_an_unwritable_state_folder_is_exit_2(archive, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    code, out = nightly(archive, blocker / "state")
    assert code == 2 and "state folder" in out["stderr"]


def _run_cli(archive: Path, state: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    args = [sys.executable, "-m", "lfwbatch.cli", "nightly", str(archive), "--state", str(state)]
    return subprocess.Popen(
        args, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )


def _lines(path: Path) -> int:
    return len(path.read_text().splitlines()) if path.exists() else 0


def test_killed_runs_resume_to_the_results_of_an_uninterrupted_run(tmp_path):
    archive = tmp_path / "archive"
    write_model_welds(archive, 6, seed=11)
    clean = tmp_path / "clean"
    assert nightly(archive, clean)[0] == 0
    state = tmp_path / "killed"
    rng = np.random.default_rng(2026)
    kills = 0
    # each run is killed at a random point of its progress, not of the clock (however fast
    # the chain): after a random number of its welds are logged (always fewer than are
    # left), then a random fraction of a weld's time, often inside the next weld's writes
    targets, delays = rng.integers(0, 4, size=4), rng.uniform(0.0, 0.3, size=4)
    for target, delay in zip(targets, delays, strict=True):
        log = state / "nightly.log"
        logged = _lines(log)
        left = 6 - sum(e.state == "processed" for e in Ledger(state).entries.values())
        proc = _run_cli(archive, state)
        while proc.poll() is None and _lines(log) < logged + min(int(target), left - 1):
            time.sleep(0.01)
        time.sleep(delay)
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
            kills += 1
        proc.wait()
    assert kills >= 2, "the runs ended before they could be killed"
    code, _ = nightly(archive, state)
    assert code == 0
    assert status(state)["counts"] == status(clean)["counts"] == {
        "processed": 6, "quarantined": 0, "failed": 0,
    }  # fmt: skip
    for table in ("validation",):
        a, b = results(clean, table), results(state, table)
        assert a.height == b.height and a.equals(b)


def test_faults_get_a_report_linked_from_the_morning_page_and_machines_a_prediction(tmp_path):
    write_model_welds(tmp_path / "train", 10, seed=31)
    code, _, err = invoke(["limits", "build", tmp_path / "train", "--out", tmp_path / "db"])
    assert code == 0, err
    archive = tmp_path / "archive"
    write_model_welds(archive, 2, seed=32)
    faulty = with_forging_oscillation(model_weld(5, seed=32), amplitude_n=20e3)
    write_weld(faulty, archive / "faulty.parquet")
    state = tmp_path / "state"
    code, run = nightly(archive, state, "--limits", tmp_path / "db")
    assert code == 0 and run["done"]["processed"] == 3
    diagnosis = {r["weld_id"]: r for r in results(state, "diagnosis").to_dicts()}
    # the nightly's verdicts are `lfwbatch diagnose`'s, weld by weld
    code, stdout, _ = invoke(["diagnose", archive, "--limits", tmp_path / "db", "--json"])
    for rec in map(json.loads, stdout.splitlines()):
        row = diagnosis[rec["weld_id"]]
        assert (row["status"], row["fault_case"]) == (rec["status"], rec["fault_case"])
        assert json.loads(row["tripped"]) == rec["tripped"]
    assert run["faults"] == sum(r["fault_detected"] for r in diagnosis.values())
    row = diagnosis[faulty.weld_id]
    assert row["fault_detected"] and Path(row["report"]).exists()
    page = (state / "index.html").read_text()
    linked = {(state / unquote(h)).resolve() for h in re.findall(r'href="([^"]*)"', page)}
    for r in diagnosis.values():  # every fault linked to its page, healthy welds not listed
        if r["fault_detected"]:
            weld_page = pages_folder(r["report"]) / page_names([r["weld_id"]])[0]
            assert weld_page.is_file() and weld_page.resolve() in linked
        else:
            assert r["report"] is None and r["weld_id"] not in page
    prediction = json.loads((state / "prediction.json").read_text())
    (machine,) = prediction["machines"]
    assert machine["machine_id"] == "LF60-T" and machine["status"] == "ok"
    assert "LF60-T" in page and machine["message"] in page
    flows = results(state, "flow")
    assert flows.height == 3 and flows["status"].to_list() == ["ok"] * 3


def test_learn_adds_the_new_healthy_welds_to_the_limits(tmp_path):
    write_model_welds(tmp_path / "train", 10, seed=1)
    code, _, err = invoke(["limits", "build", tmp_path / "train", "--out", tmp_path / "db"])
    assert code == 0, err
    archive = tmp_path / "archive"
    new = model_weld(50, seed=3)  # healthy against these limits (tests/batch/test_limits.py)
    write_weld(new, archive / "new.parquet")
    code, run = nightly(archive, tmp_path / "state", "--limits", tmp_path / "db", "--learn")
    assert code == 0 and run["faults"] == 0
    code, stdout, _ = invoke(["limits", "show", tmp_path / "db", "--json"])
    welds = {w["weld_id"]: w for w in json.loads(stdout)["components"]["blisk-a"]["weld_list"]}
    assert len(welds) == 11 and welds[new.weld_id]["state"] == "accepted"


def _empty_database(db: Path, note: str = "") -> None:
    """A limits database without any component (every diagnosis fails)."""
    db.mkdir(exist_ok=True)
    manifest = {"format": "lfwbatch-limits", "schema_version": 1, "files": {}, "components": {}}
    (db / "manifest.json").write_text(json.dumps({**manifest, "note": note}))


def test_a_weld_without_limits_keeps_its_results_and_is_diagnosed_when_the_limits_change(
    tmp_path,
):
    archive = tmp_path / "archive"
    write_model_welds(archive, 1, seed=5)
    db, state = tmp_path / "db", tmp_path / "state"
    _empty_database(db)
    code, run = nightly(archive, state, "--limits", db)
    assert code == 0 and run["done"]["processed"] == 1 and run["not_diagnosed"] == 1
    (entry,) = Ledger(state).entries.values()
    assert entry.state == "processed" and entry.reason.startswith("not diagnosed: ")
    assert "blisk-a" in entry.reason
    # simulated and validated: its validation rows and valve flows are kept for the trend
    assert results(state, "validation").height > 0
    assert results(state, "flow")["status"].to_list() == ["ok"]
    assert results(state, "diagnosis")["status"].to_list() == ["failed"]
    assert "not diagnosed" in (state / "index.html").read_text()
    code, run = nightly(archive, state)  # a night without limits: nothing to redo
    assert code == 0 and run["retried"] == 0 and run["unchanged"] == 1
    _empty_database(db, note="another component's limits changed")
    code, run = nightly(archive, state, "--limits", db)  # not its component's: nothing
    assert code == 0 and run["retried"] == 0 and run["unchanged"] == 1
    shutil.rmtree(db)
    write_model_welds(tmp_path / "train", 3, seed=6)
    code, _, err = invoke(["limits", "build", tmp_path / "train", "--out", db, "--min-welds", "3"])
    assert code == 0, err
    code, run = nightly(archive, state, "--limits", db)  # its limits now: diagnosed
    assert code == 0 and run["retried"] == 1 and run["new"] == 0 and run["not_diagnosed"] == 0
    (entry,) = Ledger(state).entries.values()
    assert entry.state == "processed" and not entry.undiagnosed
    assert results(state, "diagnosis")["status"].to_list() != ["failed"]
    assert results(state, "validation").height == results(state, "validation").unique().height


def test_a_weld_of_another_machine_is_not_diagnosed_until_its_machine_has_limits(tmp_path):
    """Before, an LF60-2 weld was diagnosed against limits learnt on LF60-T (a false FC3 on
    the morning page); now it is processed, not diagnosed, saying why, and diagnosed once
    welds of its machine are added to the limits (which then cover both machines)."""
    archive, db, state = tmp_path / "archive", tmp_path / "db", tmp_path / "state"
    write_model_welds(tmp_path / "train", 3, seed=6)
    build = ["limits", "build", tmp_path / "train", "--out", db, "--min-welds", "3"]
    assert invoke(build)[0] == 0
    write_weld(model_weld(0, seed=5), archive / "t.parquet")
    write_weld(model_weld(0, seed=5, machine_id="LF60-2"), archive / "two.parquet")
    code, run = nightly(archive, state, "--limits", db)
    assert code == 0 and run["done"]["processed"] == 2 and run["not_diagnosed"] == 1
    entries = {e.machine_id: e for e in Ledger(state).entries.values()}
    assert not entries["LF60-T"].undiagnosed and entries["LF60-2"].undiagnosed
    assert entries["LF60-2"].reason.startswith("not diagnosed: no limits for machine LF60-2")
    code, run = nightly(archive, state, "--limits", db, "--any-machine", "--learn")
    assert code == 2 and "--any-machine" in run["stderr"]
    code, run = nightly(archive, tmp_path / "any", "--limits", db, "--any-machine")
    assert code == 0 and run["not_diagnosed"] == 0
    write_model_welds(tmp_path / "train2", 3, seed=8, machine_id="LF60-2")
    assert invoke(["limits", "build", tmp_path / "train2", "--out", db])[0] == 0
    code, run = nightly(archive, state, "--limits", db)  # its machine's limits now
    assert code == 0 and run["retried"] == 1 and run["not_diagnosed"] == 0
    assert "failed" not in results(state, "diagnosis")["status"].to_list()


def test_an_undiagnosed_weld_whose_retry_fails_keeps_no_results(tmp_path, monkeypatch):
    import lfwbatch.api

    archive = tmp_path / "archive"
    write_model_welds(archive, 1, seed=5)
    db, state = tmp_path / "db", tmp_path / "state"
    _empty_database(db)
    assert nightly(archive, state, "--limits", db)[1]["not_diagnosed"] == 1
    assert results(state, "validation").height > 0
    write_model_welds(tmp_path / "train", 3, seed=6)
    shutil.rmtree(db)
    code, _, err = invoke(["limits", "build", tmp_path / "train", "--out", db, "--min-welds", "3"])
    assert code == 0, err

    def broken(*args, **kwargs):
        raise LfwError("the model could not be loaded")

    monkeypatch.setattr(lfwbatch.api, "simulate", broken)  # in-process: --jobs 1
    code, run = nightly(archive, state, "--limits", db)
    assert code == 0 and run["retried"] == 1 and run["done"]["failed"] == 1
    assert not list((state / "results").rglob("*.parquet"))  # one state, one set of results


def test_an_undiagnosed_weld_keeps_its_retry_and_its_id_beside_copies_and_newcomers(tmp_path):
    """A copy whose path sorts first must not take the retry (both entries then named each
    other as the original and the weld was never diagnosed), and a new file claiming the
    same weld id must not take the id of a weld whose results stand."""
    archive = tmp_path / "archive"
    archive.mkdir()
    write_weld(model_weld(0, seed=5, weld_id="W1"), archive / "z_old.parquet")
    db, state = tmp_path / "db", tmp_path / "state"
    _empty_database(db)
    assert nightly(archive, state, "--limits", db)[1]["not_diagnosed"] == 1
    shutil.copy(archive / "z_old.parquet", archive / "a_copy.parquet")
    code, run = nightly(archive, state, "--limits", db)
    assert code == 0 and run["copies"] == 1
    write_weld(model_weld(1, seed=6, weld_id="W1"), archive / "b_new.parquet")
    write_model_welds(tmp_path / "train", 3, seed=6)
    shutil.rmtree(db)
    code, _, err = invoke(["limits", "build", tmp_path / "train", "--out", db, "--min-welds", "3"])
    assert code == 0, err
    code, run = nightly(archive, state, "--limits", db)
    assert code == 0 and run["retried"] == 1, run
    entries = {Path(e.path).name: e for e in Ledger(state).entries.values()}
    assert entries["z_old.parquet"].state == "processed" and not entries["z_old.parquet"].reason
    assert entries["a_copy.parquet"].reason.endswith("z_old.parquet")
    assert entries["b_new.parquet"].state == "quarantined"  # the id is z_old's
    assert results(state, "validation")["weld_id"].unique().to_list() == ["W1"]


def test_failed_welds_get_their_attempts_back_when_the_limits_database_changes(
    tmp_path, monkeypatch
):
    import lfwbatch.api

    def broken(*args, **kwargs):
        raise LfwError("the model could not be loaded")

    monkeypatch.setattr(lfwbatch.api, "simulate", broken)
    archive = tmp_path / "archive"
    write_model_welds(archive, 1, seed=5)
    db, state = tmp_path / "db", tmp_path / "state"
    _empty_database(db)
    for night in range(MAX_ATTEMPTS + 1):  # tried MAX_ATTEMPTS times, then left failed
        code, run = nightly(archive, state, "--limits", db)
        assert code == 0 and run["retried"] == (0 < night < MAX_ATTEMPTS), (night, run)
    (entry,) = Ledger(state).entries.values()
    assert entry.state == "failed" and entry.attempts == MAX_ATTEMPTS and entry.reason
    assert not (state / "results").exists() or not list((state / "results").rglob("*.parquet"))
    _empty_database(db, note="rebuilt")
    code, run = nightly(archive, state, "--limits", db)  # other limits: tried again
    assert code == 0 and run["retried"] == 1
    (entry,) = Ledger(state).entries.values()
    assert entry.state == "failed" and entry.attempts == 1


def test_the_counts_add_up_when_two_new_files_share_content(archive, tmp_path):
    work = tmp_path / "archive"
    shutil.copytree(archive, work)
    shutil.copy(work / "weld07000.parquet", work / "twin.parquet")
    code, run = nightly(work, tmp_path / "state")
    assert code == 0 and run["copies"] == 1
    assert run["files"] == run["unchanged"] + run["copies"] + run["new"] + run["retried"]
    assert sum(run["done"].values()) == run["new"] + run["retried"]


def test_an_empty_archive_and_a_run_without_limits_say_so(archive, tmp_path):
    """Under cron both read as a quiet night: an unmounted share (no files at all, first
    night) and welds that were never diagnosed (no --limits) are named on stderr/stdout."""
    (tmp_path / "empty").mkdir()
    code, _, stderr = invoke(["nightly", tmp_path / "empty", "--state", tmp_path / "s1"])
    assert code == 0 and "no weld files (*.parquet, *.csv) under" in stderr
    assert "is the share mounted?" in stderr
    code, stdout, _ = invoke(["nightly", archive, "--state", tmp_path / "s2"])
    assert code == 0 and "none diagnosed: no --limits given" in stdout


def _loky_children(pid: int) -> set[int]:
    """The live loky worker processes whose parent is ``pid``."""
    found = set()
    for proc in Path("/proc").iterdir():
        try:
            stat = (proc / "stat").read_text().rsplit(")", 1)[1].split()
            cmd = (proc / "cmdline").read_bytes()
        except (OSError, IndexError):
            continue
        if int(stat[1]) == pid and stat[0] != "Z" and b"LokyProcess" in cmd:
            found.add(int(proc.name))
    return found


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def test_sigterm_while_the_workers_start_stops_them_too(archive, tmp_path):
    """SIGTERM as soon as the workers are started (they are loading the chain while the
    archive is hashed): the run exits 143 and leaves no worker running (before, the main
    process died at once and its two workers lived on, 190 MB each)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    args = [sys.executable, "-m", "lfwbatch.cli", "nightly", str(archive), "--state",
            str(tmp_path / "state"), "--jobs", "2"]  # fmt: skip
    run = subprocess.Popen(args, cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                           stderr=subprocess.PIPE)  # fmt: skip
    deadline = time.monotonic() + 60
    workers: set[int] = set()
    while len(workers) < 2 and run.poll() is None and time.monotonic() < deadline:
        workers = _loky_children(run.pid)
        time.sleep(0.01)
    assert len(workers) == 2, "the run's workers did not start"
    run.send_signal(signal.SIGTERM)
    assert run.wait(timeout=60) == 128 + signal.SIGTERM, run.stderr.read()
    deadline = time.monotonic() + 20
    while any(_alive(p) for p in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_alive(p) for p in workers)
