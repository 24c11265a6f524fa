"""Fixtures for report tests: a Chromium for browser tests, a small synthetic validation."""

from __future__ import annotations

import os

import pytest
from validation_data import SMALL_SIGNALS, synthetic_validation

from lfwbatch.report import write_validation_report
from lfwbatch.report.browser import find_chromium


@pytest.fixture(scope="session")
def chromium() -> str:
    """Path of headless Chromium. Skipped when absent, except in CI (``$CI`` set): there
    its absence fails, so a CI image without Chromium cannot pass the browser tests."""
    path = find_chromium()
    if path is None:
        if os.environ.get("CI"):
            pytest.fail("Chromium is required in CI: apt-get install chromium fonts-liberation")
        pytest.skip("Chromium not installed (apt-get install chromium); CI=1 makes this a failure")
    return path


@pytest.fixture(scope="session")
def small_validation():
    """(table, examples) of 6 synthetic welds × 3 signals (one without a thesis figure)."""
    return synthetic_validation(n_welds=6, signals=SMALL_SIGNALS)


@pytest.fixture(scope="session")
def validation_report(tmp_path_factory, small_validation):
    """Path of the validation report of :func:`small_validation`."""
    table, examples = small_validation
    out = tmp_path_factory.mktemp("report") / "validation.html"
    return write_validation_report(table, examples, out, machine_note="synthetic archive")
