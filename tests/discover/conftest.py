"""Short synthetic archives for discovery tests (made once per session): the synthetic
plant (richer than the model, :mod:`lfwbatch.synth`) with one concealed effect raised to
the size real machines show, and without any."""

from __future__ import annotations

from pathlib import Path

import pytest

from lfwbatch.synth.archive import synthesize

SHORT = 0.3
N_WELDS = 4


def _archive(tmp: pytest.TempPathFactory, case: str, magnitude: float = 1.0) -> list[Path]:
    out = tmp.mktemp(case)
    report = synthesize(out, case, n=N_WELDS, seed=4, component="blisk-a",
                        duration_scale=SHORT, magnitude=magnitude)  # fmt: skip
    return [w.weld_path for w in report.welds]


@pytest.fixture(scope="session")
def supply_drop(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """Welds of a plant whose supply pressure sags under flow (4 x the plant's default)."""
    return _archive(tmp_path_factory, "effect-supply-drop", 4.0)


@pytest.fixture(scope="session")
def nominal(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """Fault-free welds with machine spread and weld-to-weld variation, no effect."""
    return _archive(tmp_path_factory, "nominal")
