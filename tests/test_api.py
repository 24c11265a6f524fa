"""The in-memory API (docs/api.md) and the model as a value through the command line."""

from __future__ import annotations

import json
import re
import sys
import tomllib
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

import lfwbatch
from lfwbatch.io.recording import write_weld
from lfwbatch.sim.terms import TERMS
from lfwbatch.sim.value import load_model
from tests.cli.conftest import invoke
from tests.modelwelds import model_weld, write_model_welds

DOC = Path(__file__).resolve().parents[1] / "docs" / "api.md"
ALL_TERMS = tuple(TERMS)


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    """docs/api.md's folder: an archive of model welds and a limits database built from it."""
    root = tmp_path_factory.mktemp("api")
    write_model_welds(root / "archive", 9, seed=0)
    code, _, stderr = invoke(["limits", "build", root / "archive", "--out", root / "limits-db"])
    assert code == 0, stderr
    return root


def model_file(out: Path) -> Path:
    (path,) = sorted((out / "model").rglob("*.parquet"))
    return path


def test_importing_lfwbatch_stays_light():
    import subprocess

    code = (
        "import sys, lfwbatch; print([m for m in ('numba', 'scipy', 'polars') if m in sys.modules])"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"
    assert callable(lfwbatch.simulate) and "diagnose" in dir(lfwbatch)


def test_the_documented_notebook_runs(workspace, monkeypatch, capsys):
    cells = re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)
    assert len(cells) >= 5
    monkeypatch.chdir(workspace)
    namespace: dict = {}
    for cell in cells:
        exec(compile(cell, str(DOC), "exec"), namespace)
    printed = capsys.readouterr().out
    assert "True" in printed and "healthy" in printed
    assert "nearest: fourth_stage.flow_constant" in printed
    assert "('spool-lap',)" in printed
    assert (workspace / "trial.toml").exists()


def test_api_gives_the_channels_lfwbatch_simulate_writes(workspace):
    path = workspace / "archive" / "weld00004.parquet"
    code, _, stderr = invoke(["simulate", path, "--out", workspace / "sim-cli"])
    assert code == 0, stderr
    stored = pq.read_table(model_file(workspace / "sim-cli")).to_pydict()
    result = lfwbatch.simulate(lfwbatch.read_weld(path), lfwbatch.load_model())
    assert result.ok
    for name, values in stored.items():
        if name == "time_s":
            continue
        np.testing.assert_allclose(result.channels[name], values, rtol=1e-12, atol=0.0)


def test_diagnosis_has_the_fields_of_the_json_line(workspace):
    weld_path = workspace / "archive" / "weld00005.parquet"
    code, stdout, _ = invoke(["diagnose", weld_path, "--limits", workspace / "limits-db", "--json"])
    assert code == 0
    line = json.loads(stdout)
    found = lfwbatch.diagnose(
        lfwbatch.read_weld(weld_path),
        lfwbatch.load_model(),
        lfwbatch.open_limits(workspace / "limits-db"),
    )
    record = found.to_record()
    assert list(record) == list(line)
    assert {k: v for k, v in record.items() if k != "source"} == {
        k: v for k, v in line.items() if k != "source"
    }


def test_valve_b_with_its_own_entries_differs_from_valve_a_through_the_cli(tmp_path):
    """Valve B's 4th-stage flow constant 10 % above A's: B passes more flow, its spool stays
    where A's is (the spool is positioned by its analog loop and its metering does not load
    it, eqs 22-31); B's 3rd-stage flow constant 10 % up moves B's spool too."""
    model = load_model()
    kv4 = model.value("fourth_stage.flow_constant")
    kv3 = model.value("third_stage.flow_constant")
    flow = {"fourth_stage.valve_b.flow_constant": 1.1 * kv4}
    model.with_params(flow).to_sheet(tmp_path / "b4.toml")
    model.with_params({**flow, "third_stage.valve_b.flow_constant": 1.1 * kv3}).to_sheet(
        tmp_path / "b34.toml"
    )
    weld = write_weld(model_weld(0, seed=5), tmp_path / "w.parquet")
    runs = {}
    for sheet in (None, "b4.toml", "b34.toml"):
        out = tmp_path / f"out-{sheet}"
        args = ["simulate", weld, "--out", out] + (["--machine", tmp_path / sheet] if sheet else [])
        code, _, stderr = invoke(args)
        assert code == 0, stderr
        runs[sheet] = {
            k: np.asarray(v) for k, v in pq.read_table(model_file(out)).to_pydict().items()
        }
    same, b4, b34 = runs[None], runs["b4.toml"], runs["b34.toml"]
    np.testing.assert_array_equal(same["valve_a_spool_m"], same["valve_b_spool_m"])
    np.testing.assert_array_equal(same["valve_a_q1_m3_s"], same["valve_b_q1_m3_s"])
    np.testing.assert_array_equal(b4["valve_a_spool_m"], b4["valve_b_spool_m"])
    # same opening, 10 % more conductance: valve B's flow is A's times 1.1 (both lands)
    ratio = b4["valve_b_q1_m3_s"] / np.where(
        b4["valve_a_q1_m3_s"] == 0, np.nan, b4["valve_a_q1_m3_s"]
    )
    assert np.nanmedian(ratio) == pytest.approx(1.1, rel=1e-6)
    gap = np.max(np.abs(b34["valve_a_spool_m"] - b34["valve_b_spool_m"]))
    assert gap > 1e-3 * np.max(np.abs(b34["valve_a_spool_m"]))
    assert np.max(np.abs(b34["valve_a_q1_m3_s"] - b34["valve_b_q1_m3_s"])) > 0.0


@pytest.fixture(scope="module")
def with_terms():
    """The packaged model with every term composed (at zero: the thesis model's values)."""
    return load_model().with_terms(*ALL_TERMS)


def test_terms_at_zero_are_the_thesis_model_and_add_their_columns(with_terms, tmp_path):
    weld = model_weld(1, seed=5)
    base = lfwbatch.simulate(weld, load_model())
    extended = lfwbatch.simulate(weld, with_terms)
    assert with_terms.terms == ALL_TERMS and extended.ok
    for name, values in base.channels.items():
        np.testing.assert_array_equal(extended.channels[name], values, err_msg=name)
    np.testing.assert_array_equal(extended.channels["supply_drop_pa"], 0.0)
    with_terms.to_sheet(tmp_path / "terms.toml")
    path = write_weld(weld, tmp_path / "w.parquet")
    code, _, stderr = invoke(
        ["simulate", path, "--out", tmp_path / "out", "--machine", tmp_path / "terms.toml"]
    )
    assert code == 0, stderr
    assert "supply_drop_pa" in pq.read_schema(model_file(tmp_path / "out")).names


def test_each_term_changes_the_run_without_recompiling(with_terms):
    weld = model_weld(1, seed=5)
    base = lfwbatch.simulate(weld, with_terms)
    runner = with_terms.composition
    cases = {
        "fourth_stage.valve_b.overlap": (0.5, "valve_b_spool_m"),
        "third_stage.hysteresis": (0.4, "servo_drive"),
        "fourth_stage.flow_force_per_land_1": (4e-4, "valve_a_spool_m"),
        "supply.supply_pressure_drop": (15e5, "actuator_p1_pa"),
    }
    for name, (value, channel) in cases.items():
        trial = with_terms.with_params({name: value})
        assert trial.composition is runner  # a value change: the same compiled model
        res = lfwbatch.simulate(weld, trial)
        assert res.ok, (name, res.reason)
        change = np.max(np.abs(res.channels[channel] - base.channels[channel]))
        assert change > 1e-3 * np.std(base.channels[channel]), name
    drop = lfwbatch.simulate(weld, with_terms.with_params({"supply.supply_pressure_drop": 15e5}))
    assert 1e4 < drop.channels["supply_drop_pa"].max() < 15e5


def test_a_non_zero_overlap_changes_the_simulation_through_the_cli(with_terms, tmp_path):
    with_terms.with_params({"fourth_stage.overlap": 0.5}).to_sheet(tmp_path / "lap.toml")
    path = write_weld(model_weld(2, seed=5), tmp_path / "w.parquet")
    for sheet, out in ((None, "base"), (tmp_path / "lap.toml", "lap")):
        code, _, stderr = invoke(
            ["simulate", path, "--out", tmp_path / out] + (["--machine", sheet] if sheet else [])
        )
        assert code == 0, stderr
    base = pq.read_table(model_file(tmp_path / "base")).to_pydict()
    lap = pq.read_table(model_file(tmp_path / "lap")).to_pydict()
    diff = np.max(np.abs(np.asarray(base["valve_a_spool_m"]) - lap["valve_a_spool_m"]))
    assert diff > 1e-3 * np.std(base["valve_a_spool_m"])


def sheet_with(tmp_path: Path, extra: str, edit: tuple[str, str] | None = None) -> Path:
    text = (Path(lfwbatch.__file__).parent / "machine" / "lf60.toml").read_text()
    if edit:
        assert edit[0] in text
        text = text.replace(*edit)
    path = tmp_path / "sheet.toml"
    path.write_text(text + extra)
    return path


@pytest.mark.parametrize(
    ("extra", "edit", "named"),
    [
        ("\n[terms.spool-lapp]\n", None, "terms.spool-lapp"),
        ("\n[terms.supply-drop]\ntau = { value = 1e-3, unit = \"s\", source = \"x\" }\n", None, "terms.supply-drop.tau"),
        ("", ('overlap = { value = 0, unit = "%", source = "thesis Table 4" }',
              'overlap = { value = 1, unit = "%", source = "thesis Table 4" }'), "third_stage.overlap"),
        ("", ('apc_quadrature = { value = 0.25,', 'apc_quadrature = { value = 0.3,'), "controller.apc_quadrature"),
        ("\n[fourth_stage.valve_b]\nflow_konstant = { value = 1e-5, unit = \"m^3/s/Pa^0.5\", source = \"x\" }\n",
         None, "fourth_stage.valve_b.flow_konstant"),
    ],
)  # fmt: skip
def test_sheets_the_model_cannot_honour_are_refused_naming_the_key(tmp_path, extra, edit, named):
    sheet = sheet_with(tmp_path, extra, edit)
    path = write_weld(model_weld(3, seed=5), tmp_path / "w.parquet")
    code, _, stderr = invoke(["simulate", path, "--out", tmp_path / "out", "--machine", sheet])
    assert code == 2
    assert named in stderr and "Traceback" not in stderr


def test_a_sheet_written_after_with_params_reproduces_the_in_memory_model(workspace, tmp_path):
    model = load_model()
    trial = model.with_params(
        {"fourth_stage.valve_b.flow_constant": 1.05 * model.value("fourth_stage.flow_constant"),
         "mechanics.friction_constant": 1700.0}
    )  # fmt: skip
    sheet = trial.to_sheet(tmp_path / "trial.toml")
    again = load_model(sheet)
    assert again.key == trial.key != model.key and again.params == trial.params
    original = tomllib.loads((Path(lfwbatch.__file__).parent / "machine" / "lf60.toml").read_text())
    written = tomllib.loads(sheet.read_text())
    assert written["mechanics"]["friction_constant"]["value"] == 1700.0
    assert written["fourth_stage"]["valve_b"]["flow_constant"]["value"] == pytest.approx(
        1.05 * original["fourth_stage"]["flow_constant"]["value"]
    )
    weld_path = workspace / "archive" / "weld00006.parquet"
    weld = lfwbatch.read_weld(weld_path)
    in_memory = lfwbatch.simulate(weld, trial)
    out = tmp_path / "out"
    for command in (
        ["simulate", weld_path, "--out", out],
        ["validate", weld_path, "--out", tmp_path / "val"],
        ["limits", "build", workspace / "archive", "--out", tmp_path / "db", "--json"],
    ):
        code, _, stderr = invoke([*command, "--machine", sheet])
        assert code == 0, (command[0], stderr)
    stored = pq.read_table(model_file(out)).to_pydict()
    for name in ("position_m", "valve_b_q1_m3_s", "force_n"):
        np.testing.assert_allclose(stored[name], in_memory.channels[name], rtol=1e-12, atol=0.0)
    assert (
        json.loads(pq.read_schema(model_file(out)).metadata[b"lfw_model"])["model_key"] == trial.key
    )
    code, stdout, stderr = invoke(
        ["diagnose", weld_path, "--limits", tmp_path / "db", "--json", "--machine", sheet]
    )
    assert code == 0, stderr
    assert json.loads(stdout)["status"] in ("healthy", "fault")
    # the database was built with the trial model: the packaged model is refused by it
    code, stdout, _ = invoke(["diagnose", weld_path, "--limits", tmp_path / "db", "--json"])
    assert json.loads(stdout)["status"] == "failed"
