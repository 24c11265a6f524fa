"""DIR/machine.toml: a normal sheet with the accepted values and their intervals."""

from __future__ import annotations

from importlib import resources

import pytest

from lfwbatch.discover.engine import Setup
from lfwbatch.discover.explain import Fit
from lfwbatch.discover.library import candidate
from lfwbatch.discover.run import _write_sheet
from lfwbatch.sim.value import load_model


@pytest.mark.parametrize(
    ("effect", "x"),
    [("flow-force", (3e-4,)), ("supply-pressure-drop", (2e6, 3e-3)), ("seal-friction", (2e3, 1e3))],
)
def test_every_accepted_value_reads_back_from_the_written_sheet(tmp_path, effect, x):
    c = candidate(effect)
    f = Fit(c, x, tuple((0.9 * v, 1.1 * v) for v in x), 1.0, 0.5, 1000, 3)
    path = _write_sheet(Setup(None, (c.term,)), f.values, [(f,)], tmp_path, 6)
    model = load_model(path)  # a normal sheet: it loads
    assert c.term in model.terms
    for name, v in f.values.items():
        assert model.value(name) == pytest.approx(v, rel=1e-9)
    assert path.read_text().count("ci95") >= len(f.values)


def test_calibrated_values_refitted_beside_a_term_are_written_without_a_stale_interval(tmp_path):
    c = candidate("actuator-leakage")
    text = resources.files("lfwbatch.machine").joinpath("lf60.toml").read_text("utf-8")
    calibrated = tmp_path / "calibrated.toml"
    line = 'unit_si = "Pa", source = "thesis Table 4" }'
    calibrated.write_text(text.replace(line, 'unit_si = "Pa", ci95 = [0.95, 0.97] }', 1))
    assert "ci95" in load_model(calibrated).machine.raw["fluid"]["bulk_modulus"]
    f = Fit(c, (1.5e-6,), ((1.4e-6, 1.6e-6),), 1.0, 0.5, 1000, 3, {"fluid.bulk_modulus": 0.93e9})
    path = _write_sheet(Setup(str(calibrated), (c.term,)), f.values, [(f,)], tmp_path, 6)
    model = load_model(path)
    assert model.value("fluid.bulk_modulus") == pytest.approx(0.93e9, rel=1e-9)
    assert model.value("actuator.cross_port_bleed") == pytest.approx(1.5e-6, rel=1e-9)
    assert "ci95" not in model.machine.raw["fluid"]["bulk_modulus"]


def test_machine_toml_is_the_calibrated_input_when_nothing_is_found():
    """With --machine a sheet `lfwbatch calibrate` wrote and nothing found, machine.toml is
    that sheet as given (a field review on an unseen plant, nothing concealed: discovery's
    own step, which keeps the transducers' errors in its objective, had moved the bulk
    modulus 6 % off and made 8 held-out signals worse). With an accepted term the refitted
    values go with it: written onto the input's values instead, the cross-port bleed of the
    moved plant took the held-out spools from 0.34 to 11.8 % NRMSE, the calibrated
    4th-stage flow gain having taken up part of the bleed."""
    from lfwbatch.discover.run import keeps_input_sheet

    earlier = ("fluid.bulk_modulus",)
    assert keeps_input_sheet(earlier, True, [])
    assert not keeps_input_sheet(earlier, True, [("a term",)])
    assert not keeps_input_sheet((), True, [])  # the packaged sheet: discovery's calibration
    assert not keeps_input_sheet(earlier, False, [])  # not re-calibrated: the input anyway
