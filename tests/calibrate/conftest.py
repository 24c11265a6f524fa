"""Short synthetic archives for calibration tests (made once per session).

``moved``: four short blisk-a welds of the ``moved-plant`` case. Its prior sheet is the
plant's true sheet with :data:`FITTED` put back to the packaged sheet's values, so a fit
of those two must find the moved values and nothing else is wrong.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from lfwbatch.calibrate.sheet import dump_raw
from lfwbatch.machine import load_machine
from lfwbatch.synth.archive import synthesize

SHORT = 0.3
FITTED = ("components.blisk-a.resonator_precharge_pa", "fourth_stage.flow_constant")


@pytest.fixture(scope="session")
def moved(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[Path], dict[str, float], Path]:
    """(weld files, true values, prior sheet path)."""
    out = tmp_path_factory.mktemp("moved")
    report = synthesize(out, "moved-plant", n=4, seed=5, component="blisk-a", duration_scale=SHORT)
    table = json.loads(report.case_truth.read_text())["moved_parameters"]
    truth = {k: v["true"] for k, v in table.items()}
    others = {k: v for k, v in truth.items() if k not in FITTED}
    prior = out / "prior.toml"
    prior.write_text(dump_raw(load_machine().with_values(others).raw))
    return [w.weld_path for w in report.welds], truth, prior


@pytest.fixture(scope="session")
def with_fault(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[Path], Path]:
    """(three nominal short welds, one short weld with a strong fc3 fault)."""
    out = tmp_path_factory.mktemp("fault")
    kw = dict(component="blisk-a", duration_scale=SHORT)
    nominal = synthesize(out / "nominal", "nominal", n=3, seed=8, **kw)
    faulty = synthesize(out / "fc3", "fc3", n=1, seed=9, magnitude=3.0, **kw)
    return [w.weld_path for w in nominal.welds], faulty.welds[0].weld_path
