"""Fixtures for the limits tests: a database learnt from synthetic fault-free welds."""

from __future__ import annotations

import pytest

from lfwbatch.limits import LimitSettings, build_limits, open_limits, summarise

from .synthetic import healthy_welds

SHEET = "5" * 64
MODEL = "m" * 64


@pytest.fixture(scope="session")
def settings() -> LimitSettings:
    return LimitSettings()


@pytest.fixture(scope="session")
def summaries(settings):
    """Summaries of 12 fault-free welds of blisk-a (burn-off 1.2 s ± 20 %)."""
    return [summarise(w, settings) for w in healthy_welds(12, seed=7)]


@pytest.fixture(scope="session")
def limits(tmp_path_factory, summaries):
    """Component limits of blisk-a learnt from the 12 fault-free welds."""
    path = tmp_path_factory.mktemp("limits") / "db"
    build_limits(path, summaries, component="blisk-a", sheet_sha256=SHEET, model_sha256=MODEL)
    return open_limits(path).component_limits("blisk-a", sheet_sha256=SHEET, model_sha256=MODEL)
