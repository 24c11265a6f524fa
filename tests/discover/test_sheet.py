"""DIR/machine.toml: a normal sheet with the accepted values and their intervals."""

from __future__ import annotations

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
