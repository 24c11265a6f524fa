"""What real archives hold (issue 15), end to end through the CLI on files the tests write:
wrong set points, other sample rates, copies and clashing ids, exit codes, a locked or
edited database, and what `limits show/remove` say."""

from __future__ import annotations

import dataclasses
import json
import shutil
import signal

import pytest

from lfwbatch.io.lock import LOCK_FILE
from lfwbatch.io.recording import write_weld
from lfwbatch.io.repair import resample_weld
from tests.cli.conftest import invoke
from tests.io.test_lock import HOLDER, _python
from tests.modelwelds import model_weld, with_forging_oscillation, write_model_welds


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    root = tmp_path_factory.mktemp("archives")
    write_model_welds(root / "train", 10, seed=1)
    code, _, stderr = invoke(["limits", "build", root / "train", "--out", root / "db", "--json"])
    assert code == 0, stderr
    return root


def _diagnose(*args):
    code, stdout, stderr = invoke(["diagnose", *args, "--json"])
    return code, [json.loads(line) for line in stdout.splitlines()], stderr


def _meta(weld, **changes):
    return dataclasses.replace(weld, metadata={**weld.metadata, **changes})


def test_wrong_set_points_give_no_false_alarm(root, tmp_path):
    base = model_weld(70, seed=4)
    files = [
        write_weld(_meta(base, weld_id="f60", frequency_hz=60.0), tmp_path / "f60.parquet"),
        write_weld(_meta(base, weld_id="f500", frequency_hz=500.0), tmp_path / "f500.parquet"),
        write_weld(_meta(base, weld_id="a-mm", amplitude_m=1.5), tmp_path / "amm.parquet"),
    ]
    code, out, _ = invoke(["check", *files, "--json"])
    assert code == 0  # usable: a warning each, the measured value used
    kinds = [[p["kind"] for p in f["problems"]] for f in json.loads(out)["files"]]
    assert kinds == [["metadata_mismatch"]] * 3
    code, records, stderr = _diagnose(*files, "--limits", root / "db")
    assert code == 0, stderr
    assert [r["status"] for r in records] == ["healthy"] * 3
    assert [r["notes"][0].split("=")[0] for r in records] == [
        "metadata:frequency_hz", "metadata:frequency_hz", "metadata:amplitude_m"
    ]  # fmt: skip


def test_a_weld_at_another_rate_is_resampled_or_refused(root, tmp_path):
    manifest = json.loads((root / "db" / "manifest.json").read_text())
    assert manifest["components"]["blisk-a"]["sample_rate_hz"] == 2048.0
    fast = write_weld(model_weld(71, seed=4, rate_hz=4096.0), tmp_path / "fast.parquet")
    upsampled = write_weld(resample_weld(model_weld(72, seed=4), 4096.0), tmp_path / "up.parquet")
    triple = write_weld(model_weld(75, seed=4, rate_hz=6144.0), tmp_path / "triple.parquet")
    code, records, stderr = _diagnose(fast, upsampled, triple, "--limits", root / "db")
    assert code == 0, stderr
    for rec, rate in zip(records, ("4096", "4096", "6144"), strict=True):
        assert rec["status"] == "healthy", rec
        assert rec["notes"] == [
            f"recorded at {rate} Hz, the limits were learnt at 2048 Hz: resampled onto 2048 Hz"
        ]
    # no whole multiple: linear resampling trips healthy welds (docs/archives.md), so refused
    odd = write_weld(model_weld(76, seed=4, rate_hz=3000.0), tmp_path / "odd.parquet")
    code, (rec,), _ = _diagnose(odd, "--limits", root / "db")
    assert code == 2 and rec["status"] == "failed"
    assert "recorded at 3000 Hz, which is not a whole multiple of the 2048 Hz" in rec["error"]
    code, table, _ = invoke(["diagnose", odd, "--limits", root / "db"])
    assert code == 2 and "not diagnosed" in table and "failed" not in table  # as the HTML says
    slow = write_weld(model_weld(73, seed=4, rate_hz=1000.0), tmp_path / "slow.parquet")
    code, (rec,), _ = _diagnose(slow, "--limits", root / "db")
    assert code == 2 and rec["status"] == "failed"
    assert (
        "recorded at 1000 Hz, below the 2048 Hz the limits of 'blisk-a' were learnt at"
        in (rec["error"])
    )


@pytest.fixture
def messy(tmp_path):
    """Three welds, a byte-identical copy of the first, and two files sharing one id."""
    arch = tmp_path / "arch"
    first, *_ = write_model_welds(arch, 3, seed=6)
    (arch / "copies").mkdir()
    copy = shutil.copy(first, arch / "copies" / first.name)
    write_weld(model_weld(80, seed=6, weld_id="CLASH-1"), arch / "clash-a.parquet")
    write_weld(model_weld(81, seed=6, weld_id="CLASH-1"), arch / "clash-b.parquet")
    first, copy = sorted([str(first), str(copy)])  # the first in sorted order is processed
    return arch, first, copy


def test_copies_run_once_and_clashing_ids_fail_alone(messy, tmp_path):
    arch, first, copy = messy
    code, out, _ = invoke(["check", arch, "--json"])
    assert code == 2
    checked = {f["file"]: f for f in json.loads(out)["files"]}
    assert json.loads(out)["usable"] == 4
    code, out, _ = invoke(["simulate", arch, "--out", tmp_path / "sim", "--json"])
    assert code == 2  # bad input, no failed simulation
    rows = {r["source"]: r for r in map(json.loads, out.splitlines())}
    assert len(rows) == 6
    assert rows[copy]["status"] == "duplicate" and first in rows[copy]["reason"]
    for name in ("clash-a", "clash-b"):
        path = str(arch / f"{name}.parquet")
        (problem,) = checked[path]["problems"]  # check's message, word for word
        assert rows[path]["status"] == "unreadable" and problem["message"] in rows[path]["reason"]
    written = [r["model_file"] for r in rows.values() if r["model_file"]]
    assert len(written) == len(set(written)) == 3  # one file per weld, never two welds in one
    assert len(list((tmp_path / "sim" / "model").rglob("*.parquet"))) == 3
    code, out, _ = invoke(["validate", arch, "--out", tmp_path / "val", "--json"])
    assert code == 2
    inputs = json.loads(out)["inputs"]
    assert inputs["total"] == 6
    assert inputs["by_status"] == {"duplicate": 1, "ok": 3, "unreadable": 2}
    assert json.loads(out)["welds"] == 3
    html = (tmp_path / "val" / "validation.html").read_text()
    assert "6 input file(s): 1 duplicate, 3 ok, 2 unreadable" in html


def test_a_fault_wins_the_exit_code_and_json_does_not_change_it(root, messy, tmp_path):
    arch, _, copy = messy
    faulty = write_weld(
        with_forging_oscillation(model_weld(74, seed=4), 3000.0), tmp_path / "faulty.parquet"
    )
    code, records, _ = _diagnose(arch, "--limits", root / "db")
    assert code == 2  # no fault, some input bad
    assert {r["source"]: r["status"] for r in records}[copy] == "duplicate"
    code, records, _ = _diagnose(arch, faulty, "--limits", root / "db")
    assert code == 1  # the fault is what a cron job alerts on, whatever else happened
    assert len(records) == 7 and "fault" in {r["status"] for r in records}
    code, _, _ = invoke(["diagnose", arch, faulty, "--limits", root / "db"])
    assert code == 1
    (root / "train" / "junk.parquet").write_bytes(b"not parquet")
    try:
        for extra in ([], ["--json"]):
            code, _, stderr = invoke(
                ["limits", "build", root / "train", "--out", root / "db", *extra]
            )
            assert code == 2, stderr
    finally:
        (root / "train" / "junk.parquet").unlink()


def test_show_lists_every_weld_and_remove_says_what_it_does_not_hold(root, tmp_path):
    db = tmp_path / "db"
    shutil.copytree(root / "db", db)
    code, out, _ = invoke(["limits", "show", db, "--json"])
    assert code == 0
    welds = json.loads(out)["components"]["blisk-a"]["weld_list"]
    assert len(welds) == 10 and {w["state"] for w in welds} == {"accepted"}
    assert all(len(w["date"]) == 10 for w in welds)
    gone = welds[0]["weld_id"]
    assert invoke(["limits", "remove", db, gone])[0] == 0
    code, out, _ = invoke(["limits", "show", db, "--json"])
    states = {w["weld_id"]: w for w in json.loads(out)["components"]["blisk-a"]["weld_list"]}
    assert states[gone]["state"] == "removed" and "removed by the user" in states[gone]["reason"]
    code, out, _ = invoke(["limits", "show", db])
    assert gone in out and "removed" in out
    code, _, stderr = invoke(["limits", "remove", db, "LF60-T_20991231_999"])
    assert code == 2
    assert "LF60-T_20991231_999 are not in the limits database" in stderr
    assert "nothing was removed" in stderr


def test_a_manifest_naming_a_file_outside_the_database_is_refused(root, tmp_path):
    db = tmp_path / "db"
    shutil.copytree(root / "db", db)
    manifest = json.loads((db / "manifest.json").read_text())
    shutil.copy(db / manifest["files"]["envelopes"], tmp_path / "outside.parquet")
    manifest["files"]["envelopes"] = "../outside.parquet"
    (db / "manifest.json").write_text(json.dumps(manifest))
    weld = write_weld(model_weld(75, seed=4), tmp_path / "w.parquet")
    code, (rec,), _ = _diagnose(weld, "--limits", db)
    assert code == 2
    assert "names the file '../outside.parquet', which is not a file name inside" in rec["error"]


def test_a_second_writer_fails_clearly_and_a_killed_one_leaves_no_lock(root, tmp_path):
    db = tmp_path / "db"
    shutil.copytree(root / "db", db)
    holder = _python(HOLDER, str(db))  # another writer, in its own process
    try:
        assert holder.stdout.readline().strip() == "held"
        code, _, stderr = invoke(["limits", "build", root / "train", "--out", db])
        assert code == 75
        assert f"limits database {db} is locked by pid {holder.pid}" in stderr
        manifest = json.loads((db / "manifest.json").read_text())
        weld_id = manifest["components"]["blisk-a"]["welds"][0]["weld_id"]
        code, _, stderr = invoke(["limits", "remove", db, weld_id, "--wait", "0.3"])
        assert code == 75 and "one writer at a time" in stderr
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    finally:
        holder.kill()
        holder.wait()
        holder.stdout.close()
        holder.stderr.close()
    assert (db / LOCK_FILE).exists()  # left by the killed writer
    code, out, stderr = invoke(["limits", "build", root / "train", "--out", db, "--json"])
    assert code == 0, stderr  # its owner is dead: the lock is stale and broken
    assert json.loads(out)["components"][0]["already_present"]
    assert not (db / LOCK_FILE).exists()


def test_an_id_the_database_holds_with_other_content_is_left_out_alone(root, tmp_path):
    db = tmp_path / "db"
    shutil.copytree(root / "db", db)
    stored = model_weld(0, seed=1).weld_id  # the first training weld's id
    clash = write_weld(model_weld(90, seed=1, weld_id=stored), tmp_path / "new" / "a.parquet")
    fresh = write_weld(model_weld(91, seed=1), tmp_path / "new" / "b.parquet")
    code, out, _ = invoke(["limits", "build", tmp_path / "new", "--out", db, "--json"])
    assert code == 2  # bad input for one weld; the other is used
    doc = json.loads(out)
    (not_used,) = doc["not_used"]
    assert not_used["source"] == str(clash) and "two different contents" in not_used["reason"]
    assert doc["components"][0]["added"] == [model_weld(91, seed=1).weld_id]
    assert str(fresh) in {f["source"] for f in doc["inputs"]["files"]}


def test_a_new_database_learns_at_the_common_rate_and_resamples_the_rest(tmp_path):
    train = tmp_path / "train"
    write_model_welds(train, 9, seed=8)
    write_weld(model_weld(20, seed=8, rate_hz=4096.0), train / "fast.parquet")
    write_weld(model_weld(21, seed=8, rate_hz=1000.0), train / "slow.parquet")
    code, out, _ = invoke(["limits", "build", train, "--out", tmp_path / "db", "--json"])
    assert code == 2  # the slow weld cannot be used
    doc = json.loads(out)
    assert doc["components"][0]["welds"] == 10  # the fast one resampled and accepted
    (slow,) = doc["not_used"]
    assert slow["source"] == str(train / "slow.parquet")
    assert "recorded at 1000 Hz, below the 2048 Hz the limits of 'blisk-a'" in slow["reason"]
    manifest = json.loads((tmp_path / "db" / "manifest.json").read_text())
    assert manifest["components"]["blisk-a"]["sample_rate_hz"] == 2048.0


def test_lost_samples_raise_no_alarm_and_a_repair_is_said(root, tmp_path):
    """A lost stretch of an output is left out (never filled, never judged); the lost
    samples of an input are filled by --repair, which the diagnosis says. Filled by a
    straight line, 10 ms of a 50 Hz position tripped the spike detector: a false FC4."""
    weld = model_weld(77, seed=4)
    channels = dict(weld.channels)
    for name, start, n in (
        ("position_m", 1500, 20),
        ("force_n", 2500, 20),
        ("command_position_m", 3000, 8),
    ):
        lost = channels[name].copy()
        lost[start : start + n] = float("nan")
        channels[name] = lost
    path = write_weld(dataclasses.replace(weld, channels=channels), tmp_path / "lost.parquet")
    code, (rec,), _ = _diagnose(path, "--limits", root / "db")
    assert code == 2 and "command_position_m" in rec["error"]  # the model needs its input
    code, (rec,), stderr = _diagnose(path, "--limits", root / "db", "--repair")
    assert code == 0 and rec["status"] == "healthy", (rec, stderr)
    assert rec["notes"] == ["repair:max_gap_s=0.02:filled=8"]


def test_a_recording_cut_in_the_forging_hold_is_not_diagnosed(root, tmp_path):
    """The limits keep their welds' forging hold (median 0.6 s here); a recording whose
    hold is cut to a third is not compared with them (a hold cut at 0.9 s of 2 s was
    diagnosed FC3, "Stop welding": its early transient stretched onto the late hold)."""
    weld = model_weld(78, seed=4)
    keep = weld.time_s < weld.time_s[-1] - 0.4  # forging 1.6-2.2 s cut to 1.6-1.8 s
    cut = dataclasses.replace(
        weld, time_s=weld.time_s[keep], channels={k: v[keep] for k, v in weld.channels.items()}
    )
    path = write_weld(cut, tmp_path / "cut.parquet")
    code, (rec,), _ = _diagnose(path, "--limits", root / "db")
    assert code == 2 and rec["status"] == "failed"
    assert "forging hold lasts 0.199 s, the limits' welds 0.599 s (median)" in rec["error"]
    whole = write_weld(weld, tmp_path / "whole.parquet")
    code, (rec,), _ = _diagnose(whole, "--limits", root / "db")
    assert code == 0 and rec["status"] == "healthy"
