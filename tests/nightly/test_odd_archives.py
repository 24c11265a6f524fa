"""`lfwbatch nightly` on what real archives and cron hosts hold besides weld files: one odd
file never stops the night, and none is left out of the ledger."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest

import lfwbatch.nightly.run as nightly_run
import lfwbatch.nightly.weld as nightly_weld
from lfwbatch.errors import WriteError
from lfwbatch.nightly.scan import list_archive
from tests.modelwelds import write_model_welds
from tests.nightly.test_nightly import nightly, status


@pytest.fixture(scope="module")
def welds(tmp_path_factory) -> list[Path]:
    return write_model_welds(tmp_path_factory.mktemp("welds"), 3, seed=11)


def _files(state: Path) -> dict[str, dict]:
    return {Path(f["path"]).name: f for f in status(state)["files"]}


def _archive(tmp_path: Path, welds: list[Path]) -> Path:
    archive = tmp_path / "archive"
    archive.mkdir()
    for w in welds:
        shutil.copy(w, archive / w.name)
    return archive


def _on_hashing(monkeypatch, path: Path, before) -> None:
    """Run ``before(path)`` when the nightly hashes ``path`` (then hash it)."""
    real = nightly_run.file_sha256

    def hashing(p):
        if str(p) == str(path):
            before(p)
        return real(p)

    monkeypatch.setattr(nightly_run, "file_sha256", hashing)


def _no_permission(path) -> None:
    raise PermissionError(13, "Permission denied")


def test_an_unreadable_file_is_quarantined_and_read_again_each_night(welds, tmp_path, monkeypatch):
    """A file without read permission (hashing fails) is quarantined with the reason and
    tried every night, since a fixed permission changes neither size nor mtime."""
    archive = _archive(tmp_path, welds[:2])
    _on_hashing(monkeypatch, archive / welds[1].name, _no_permission)
    state = tmp_path / "state"
    code, run = nightly(archive, state)
    assert code == 0, run
    entry = _files(state)[welds[1].name]
    assert entry["state"] == "quarantined" and entry["reason"].startswith("unreadable_file")
    assert "read access" in entry["reason"]
    monkeypatch.undo()  # the site fixes the permission
    code, run = nightly(archive, state)
    assert code == 0 and run["done"]["processed"] == 1
    assert _files(state)[welds[1].name]["state"] == "processed"


def test_a_file_gone_between_listing_and_hashing_is_not_in_the_archive(
    welds, tmp_path, monkeypatch
):
    archive = _archive(tmp_path, welds[:2])
    _on_hashing(monkeypatch, archive / welds[0].name, os.unlink)  # the archive's mover
    code, run = nightly(archive, tmp_path / "state")
    assert code == 0, run
    assert run["files"] == 1 and set(_files(tmp_path / "state")) == {welds[1].name}


def test_names_that_are_not_utf8_and_links_to_nothing_are_quarantined_with_the_reason(
    welds, tmp_path
):
    archive = _archive(tmp_path, welds[:1])
    latin1 = os.path.join(os.fsencode(archive), b"Schwei\xdfung.parquet")
    shutil.copy(welds[1], latin1)
    os.symlink(tmp_path / "nowhere.parquet", archive / "link.parquet")
    state = tmp_path / "state"
    code, run = nightly(archive, state)
    assert code == 0, run
    files = _files(state)
    assert set(files) == {welds[0].name, "Schwei\\xdfung.parquet", "link.parquet"}
    assert files["Schwei\\xdfung.parquet"]["reason"].startswith("bad_file_name")
    assert len(files["Schwei\\xdfung.parquet"]["sha256"]) == 64
    assert files["link.parquet"]["reason"].startswith("broken_link")
    assert "nowhere.parquet" in files["link.parquet"]["reason"]
    code, run = nightly(archive, state)  # unchanged: not read again
    assert code == 0 and run["unchanged"] == 3


def test_named_pipes_are_quarantined_unopened(welds, tmp_path, pipes):
    """A named pipe called like a weld file, or as a CSV's sidecar, is quarantined as
    ``not_a_file`` with what to do, as ``check`` says it; before, hashing it hung the night
    (opening a pipe waits for a writer)."""
    archive = _archive(tmp_path, welds[:1])
    pipes.make(archive / "pipe.parquet")
    (archive / "side.csv").write_text("time_s\n0.0\n")
    pipes.make(archive / "side.json")
    state = tmp_path / "state"
    code, run = nightly(archive, state)
    assert code == 0, run
    files = _files(state)
    assert files[welds[0].name]["state"] == "processed"
    for name, pipe in (("pipe.parquet", "pipe.parquet"), ("side.csv", "side.json")):
        assert files[name]["state"] == "quarantined"
        assert files[name]["reason"] == (
            f"not_a_file: {pipe} is a named pipe (FIFO), not a regular file; it was not "
            "opened. Fix: remove it or export the weld again"
        )
    code, run = nightly(archive, state)  # unchanged: not tried again
    assert code == 0 and run["unchanged"] == 3
    assert pipes.opened == set()


def test_a_full_log_is_rotated_at_the_start_of_a_run(welds, tmp_path):
    """``nightly.log`` above 16 MiB becomes ``nightly.log.1`` (.1 becomes .2, ..., five
    kept) and the run starts a new one; before, it grew forever on a cron host."""
    archive = _archive(tmp_path, welds[:1])
    state = tmp_path / "state"
    code, _ = nightly(archive, tmp_path / "first")  # makes the state folder's files
    assert code == 0
    shutil.copytree(tmp_path / "first", state)
    log = state / "nightly.log"
    big = 16 * 2**20 + 1  # [B], sparse: nothing of it is written
    os.truncate(log, big)
    for i in range(1, 6):
        (state / f"nightly.log.{i}").write_text(f"old {i}\n")
    (archive / welds[0].name).unlink()
    shutil.copy(welds[1], archive / welds[1].name)  # one weld for the new log
    code, run = nightly(archive, state)
    assert code == 0 and run["done"]["processed"] == 1, run
    assert (state / "nightly.log.1").stat().st_size == big
    assert [(state / f"nightly.log.{i}").read_text() for i in range(2, 6)] == [
        f"old {i}\n" for i in range(1, 5)
    ]
    assert not (state / "nightly.log.6").exists()
    (line,) = log.read_text().splitlines()
    assert json.loads(line)["path"].endswith(welds[1].name)
    code, _ = nightly(archive, state)  # a small log is left as it is
    assert code == 0 and len(log.read_text().splitlines()) == 1
    assert (state / "nightly.log.1").stat().st_size == big


def test_linked_folders_are_followed_once_and_the_state_folder_is_not_listed(welds, tmp_path):
    archive = tmp_path / "archive"
    day = tmp_path / "day"
    archive.mkdir()
    day.mkdir()
    shutil.copy(welds[0], archive / welds[0].name)
    shutil.copy(welds[1], day / welds[1].name)
    (archive / "day1").symlink_to(day)
    (day / "back").symlink_to(archive)  # a loop
    state = archive / "lfw-state"
    code, run = nightly(archive, state)
    assert code == 0 and run["files"] == 2 and run["done"]["processed"] == 2
    code, run = nightly(archive, state)  # its own ledger and results are not welds
    assert code == 0 and run["files"] == 2 and run["unchanged"] == 2
    listed = [f.path for f in list_archive(archive, skip=state)]
    assert listed == [str(archive / welds[0].name), str(archive / "day1" / welds[1].name)]


def test_a_state_folder_that_cannot_take_the_results_stops_the_run_with_exit_2(
    welds, tmp_path, monkeypatch
):
    """A full disk or a results folder someone made read-only is the run's problem, not
    the weld's: exit 2 naming the folder, the weld not counted as failed, and the next run
    (space freed) processes it."""
    archive = _archive(tmp_path, welds[:1])
    real = nightly_weld.write_parquet

    def disk_full(table, path, *args, **kwargs):
        raise WriteError(f"cannot write Parquet file {path}: No space left on device")

    monkeypatch.setattr(nightly_weld, "write_parquet", disk_full)
    state = tmp_path / "state"
    code, out = nightly(archive, state)
    assert code == 2 and "No space left on device" in out["stderr"]
    assert "run again" in out["stderr"]
    monkeypatch.setattr(nightly_weld, "write_parquet", real)
    code, run = nightly(archive, state)
    assert code == 0 and run["done"] == {"processed": 1, "quarantined": 0, "failed": 0}
