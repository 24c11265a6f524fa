"""The limits database: build, extend, remove, rebuild and compatibility checks."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import polars as pl
import pytest

from lfwbatch.errors import LimitsError
from lfwbatch.limits import (
    KINDS,
    LimitSettings,
    build_limits,
    open_limits,
    rebuild_limits,
    remove_welds,
    summarise,
)

from .conftest import MODEL, SHEET
from .synthetic import fc3, weld, weld_residuals


def build(path, summaries, **kw):
    kw.setdefault("component", "blisk-a")
    kw.setdefault("sheet_sha256", SHEET)
    kw.setdefault("model_sha256", MODEL)
    return build_limits(path, summaries, **kw)


def envelopes_of(path):
    lim = open_limits(path).component_limits("blisk-a")
    return {k: v.copy() for k, v in lim.envelopes.items()}


def assert_same_envelopes(a, b):
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=str(k))  # exact: same float32 maxima


def test_round_trip_holds_the_maximum_over_welds_and_the_manifest(tmp_path, summaries, settings):
    path = tmp_path / "db"
    report = build(path, summaries)
    assert report.written and report.n_welds == 12 and len(report.added) == 12
    lim = open_limits(path).component_limits("blisk-a", sheet_sha256=SHEET, model_sha256=MODEL)
    assert lim.n_welds == 12 and lim.settings == settings
    signals = summaries[0].signals
    assert lim.signals == signals
    for i, signal in enumerate(signals):
        for j, kind in enumerate(KINDS):
            expected = np.max([s.envelopes[i, j] for s in summaries], axis=0)
            np.testing.assert_array_equal(lim.envelopes[(signal, kind)], expected)  # exact
    manifest = json.loads((path / "manifest.json").read_text())
    entry = manifest["components"]["blisk-a"]
    assert entry["component"] == "blisk-a"
    assert entry["sheet_sha256"] == SHEET and entry["model_sha256"] == MODEL
    assert [w["sha256"] for w in entry["welds"]] == [s.sha256 for s in summaries]
    assert entry["screened_out"] == []
    for key in (
        "hold_s",
        "decay_s",
        "margin",
        "persistence_s",
        "points_per_phase",
        "spike_highpass_hz",
    ):
        assert entry["settings"][key] == getattr(settings, key)
    assert entry["signals"] == dict.fromkeys(signals, 12)
    assert entry["created_at"].endswith("+00:00")
    table = pl.read_parquet(path / manifest["files"]["envelopes"])
    assert {"component", "signal", "kind", "phase", "position", "limit"} <= set(table.columns)
    assert set(table["kind"].unique()) == {"level", "spike"}
    assert table.height == len(signals) * 2 * lim.grid.size


def test_margin_is_applied_on_use(tmp_path, summaries):
    path = tmp_path / "db"
    build(path, summaries)
    lim = open_limits(path).component_limits("blisk-a")
    t = np.arange(0.0, 5.0, 1 / 2048)
    phases = {
        "contact": (0, 0.5),
        "ramp_up": (0.5, 0.8),
        "conditioning": (0.8, 2),
        "burn_off": (2, 3.3),
        "ramp_down": (3.3, 3.5),
        "forging": (3.5, 5),
    }
    raw = lim.grid.to_weld(lim.envelopes[("force_n", "level")], t, phases)
    np.testing.assert_allclose(
        lim.limit("force_n", "level", t, phases), lim.settings.margin * raw, rtol=1e-15
    )
    # the spike limit: the margined maximum, never below the tolerance bound (not margined)
    spike = np.maximum(1.5 * lim.envelopes[("force_n", "spike")], lim.spike_floor["force_n"])
    np.testing.assert_allclose(
        lim.limit("force_n", "spike", t, phases, margin=1.5),
        lim.grid.to_weld(spike, t, phases),
        rtol=1e-15,
    )
    with pytest.raises(LimitsError, match="no level limits for signal 'upset_m'"):
        lim.limit("upset_m", "level", t, phases)


def test_extending_equals_building_at_once_and_counts_no_weld_twice(tmp_path, summaries):
    at_once = tmp_path / "once"
    build(at_once, summaries)
    path = tmp_path / "db"
    build(path, summaries[:8])
    report = build(path, summaries[8:])
    assert report.added == [s.weld_id for s in summaries[8:]] and report.n_welds == 12
    assert_same_envelopes(envelopes_of(path), envelopes_of(at_once))
    floors = [open_limits(p).component_limits("blisk-a").spike_floor for p in (path, at_once)]
    assert floors[0].keys() == floors[1].keys()
    assert all(np.array_equal(floors[0][s], floors[1][s]) for s in floors[0])
    before = (path / "manifest.json").read_text()
    again = build(path, summaries)  # all 12 again: nothing new
    assert (
        not again.written
        and again.added == []
        and sorted(again.already_present) == sorted(s.weld_id for s in summaries)
    )
    assert again.n_welds == 12
    assert (path / "manifest.json").read_text() == before
    assert open_limits(path).component_limits("blisk-a").n_welds == 12


def test_a_weld_id_with_other_content_is_left_out_alone(tmp_path, summaries):
    path = tmp_path / "db"
    build(path, summaries[:8])
    clash = dataclasses.replace(summaries[9], weld_id=summaries[0].weld_id)
    report = build(path, [clash, summaries[8]])
    ((weld_id, why),) = report.conflicts
    assert weld_id == summaries[0].weld_id
    assert f"weld '{weld_id}' appears with two different contents" in why
    assert report.added == [summaries[8].weld_id] and report.n_welds == 9


def test_removal_recomputes_from_the_remaining_welds(tmp_path, summaries):
    path = tmp_path / "db"
    build(path, summaries)
    gone = [summaries[2].weld_id, summaries[5].weld_id]
    assert remove_welds(path, "blisk-a", gone) == sorted(gone)
    rest = [s for s in summaries if s.weld_id not in gone]
    reference = tmp_path / "ref"
    build(reference, rest)
    assert_same_envelopes(envelopes_of(path), envelopes_of(reference))
    entry = json.loads((path / "manifest.json").read_text())["components"]["blisk-a"]
    assert {r["weld_id"]: r["by"] for r in entry["screened_out"]} == dict.fromkeys(gone, "user")
    # building again from the same archive does not bring them back
    report = build(path, summaries)
    assert not report.written and sorted(report.excluded) == sorted(gone)
    assert open_limits(path).component_limits("blisk-a").n_welds == 10
    with pytest.raises(LimitsError, match="nope is not in the database; nothing was removed"):
        remove_welds(path, "blisk-a", ["nope"])
    with pytest.raises(LimitsError, match=rf"{gone[0]} is not among its accepted welds \(it was "
                       r"left out: removed by the user"):  # fmt: skip
        remove_welds(path, "blisk-a", [gone[0]])
    states = {w["weld_id"]: w["state"] for w in open_limits(path).weld_states("blisk-a")}
    assert [states[w] for w in gone] == ["removed"] * len(gone)
    assert list(states.values()).count("accepted") == 10


def test_the_machines_of_the_accepted_welds_are_kept(tmp_path, summaries):
    """Limits are learnt per machine: the database names the machines of its welds (before:
    none, so an LF60-2 weld was diagnosed against LF60-1's limits, as FC3); two machines'
    welds cover both; a weld that does not say, or an older database, leaves it unknown."""
    path = tmp_path / "db"
    one = [dataclasses.replace(s, machine_id="LF60-1") for s in summaries[:8]]
    two = [dataclasses.replace(s, machine_id="LF60-2") for s in summaries[8:]]
    build(path, one)
    db = open_limits(path)
    assert db.machines("blisk-a") == ("LF60-1",)
    assert db.component_limits("blisk-a").machines == ("LF60-1",)
    assert db.describe()["components"]["blisk-a"]["machines"] == ("LF60-1",)
    entry = json.loads((path / "manifest.json").read_text())["components"]["blisk-a"]
    assert entry["machines"] == ["LF60-1"]
    assert {w["machine_id"] for w in entry["welds"]} == {"LF60-1"}
    added = build(path, two).added
    assert added and open_limits(path).machines("blisk-a") == ("LF60-1", "LF60-2")
    remove_welds(path, "blisk-a", added)
    assert open_limits(path).machines("blisk-a") == ("LF60-1",)
    build(tmp_path / "unknown", [*one[:7], summaries[7]])  # one weld does not say
    assert open_limits(tmp_path / "unknown").component_limits("blisk-a").machines is None
    manifest = json.loads((path / "manifest.json").read_text())
    del manifest["components"]["blisk-a"]["machines"]  # as written before they were kept
    (path / "manifest.json").write_text(json.dumps(manifest))
    assert open_limits(path).component_limits("blisk-a").machines is None


def test_too_few_welds_say_how_many_more_are_needed(tmp_path, summaries):
    path = tmp_path / "db"
    with pytest.raises(LimitsError, match="has 5 welds.*8 are needed: add 3 more"):
        build(path, summaries[:5])
    assert not path.exists()  # nothing written
    build(path, summaries[:8])
    remove_welds(path, "blisk-a", [summaries[0].weld_id, summaries[1].weld_id])
    with pytest.raises(LimitsError, match="has 6 accepted welds, 8 are needed: add 2 more"):
        open_limits(path).component_limits("blisk-a")


def test_screened_out_welds_count_against_min_welds(tmp_path, summaries, settings):
    rng = np.random.default_rng(77)
    t, phases, r = weld(rng, 900)
    fc3(t, phases, r)
    bad = summarise(weld_residuals(t, phases, r, 900), settings)
    path = tmp_path / "db"
    with pytest.raises(
        LimitsError, match=r"would have 7 accepted .* add 1 more \(screened out: W0900: "
    ):
        build(path, [*summaries[:7], bad])
    report = build(path, [*summaries[:8], bad])
    assert [w for w, _ in report.screened_out] == ["W0900"] and report.n_welds == 8
    entry = json.loads((path / "manifest.json").read_text())["components"]["blisk-a"]
    assert (
        entry["screened_out"][0]["by"] == "screening"
        and "forging" in entry["screened_out"][0]["reason"]
    )
    # an engineer overrides the screening
    forced = build(path, [bad], include=["W0900"])
    assert forced.added == ["W0900"] and forced.n_welds == 9


def test_exclude_leaves_welds_out_and_refuses_accepted_ones(tmp_path, summaries):
    path = tmp_path / "db"
    report = build(path, summaries, exclude=[summaries[0].weld_id, "W9999"])
    assert report.excluded == [summaries[0].weld_id] and report.unmatched == ["W9999"]
    assert report.n_welds == 11
    with pytest.raises(LimitsError, match="lfwbatch limits remove"):
        build(path, summaries, exclude=[summaries[1].weld_id])


def test_incompatible_use_names_the_fix(tmp_path, summaries, settings):
    path = tmp_path / "db"
    build(path, summaries[:8])
    db = open_limits(path)
    with pytest.raises(
        LimitsError, match="no limits for component 'blisk-b'.*limits build ARCHIVE"
    ):
        db.component_limits("blisk-b")
    with pytest.raises(
        LimitsError, match="machine sheet 555555555555.*--machine SHEET.*`lfwbatch limits rebuild"
    ):
        db.component_limits("blisk-a", sheet_sha256="0" * 64)
    with pytest.raises(LimitsError, match="model mmmmmmmmmmmm.*`lfwbatch limits rebuild"):
        db.component_limits("blisk-a", model_sha256="1" * 64)
    with pytest.raises(LimitsError, match="limits rebuild"):
        build(path, summaries[8:], model_sha256="1" * 64)
    other = dataclasses.replace(settings, hold_s=0.05)
    with pytest.raises(LimitsError, match=f"hold_s {settings.hold_s:g} -> 0.05.*limits rebuild"):
        build(path, summaries[8:], settings=other)
    with pytest.raises(LimitsError, match="of component 'blisk-a', not 'blisk-b'"):
        build(path, summaries[8:], component="blisk-b")
    with pytest.raises(LimitsError, match="no limits database at .*limits build"):
        open_limits(tmp_path / "missing")


def test_rebuild_takes_a_new_model_and_keeps_user_exclusions(tmp_path, summaries):
    path = tmp_path / "db"
    build(path, summaries)
    remove_welds(path, "blisk-a", [summaries[3].weld_id])
    report = rebuild_limits(
        path, summaries, component="blisk-a", sheet_sha256=SHEET, model_sha256="2" * 64
    )
    assert report.n_welds == 11 and report.excluded == [summaries[3].weld_id]
    lim = open_limits(path).component_limits("blisk-a", model_sha256="2" * 64)
    assert lim.n_welds == 11


def test_several_components_share_a_database_and_files_stay_clean(tmp_path, summaries, settings):
    from .synthetic import healthy_welds

    path = tmp_path / "db"
    build(path, summaries[:8])
    other = [summarise(w, settings) for w in healthy_welds(8, seed=3, component="blisk-b")]
    build(path, other, component="blisk-b")
    build(path, summaries[8:])
    db = open_limits(path)
    assert db.components == ("blisk-a", "blisk-b")
    assert (
        db.component_limits("blisk-b").n_welds == 8 and db.component_limits("blisk-a").n_welds == 12
    )
    names = sorted(p.name for p in path.iterdir())
    manifest = json.loads((path / "manifest.json").read_text())
    used = {
        manifest["files"]["envelopes"],
        *(n for e in manifest["components"].values() for n in e["parts"]),
    }
    assert set(names) == used | {"manifest.json"}  # no temporary or stale files left
    assert all(n.endswith((".parquet", ".json")) for n in names)  # never pickle
    assert db.describe()["components"]["blisk-b"]["welds"] == 8


def test_settings_reject_unknown_keys_and_bad_values():
    with pytest.raises(LimitsError, match="unknown key\\(s\\) holdtime"):
        LimitSettings.from_dict({"holdtime": 1})
    with pytest.raises(LimitsError, match="decay_s must be a finite number > 0"):
        LimitSettings(decay_s=0)
    with pytest.raises(LimitsError, match="min_welds must be an integer >= 3"):
        LimitSettings(min_welds=2)
