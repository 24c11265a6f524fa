"""The calibrated values refitted beside a candidate (linearised variable projection)."""

from __future__ import annotations

import numpy as np
import pytest

from lfwbatch.discover.explain import Nuisance


def _nuisance(jac: np.ndarray, base: tuple[float, ...]) -> Nuisance:
    q, rr = np.linalg.qr(jac)
    return Nuisance(("a.x", "b.y"), base, q, np.linalg.pinv(rr))


def test_what_the_calibrated_values_can_take_is_projected_out_and_returned_as_values():
    rng = np.random.default_rng(1)
    jac = rng.normal(size=(200, 2))
    free = _nuisance(jac, (2.0, 5e-6))
    rel = np.array([0.03, -0.1])  # the residual that relative changes of -3 %, +10 % remove
    other = rng.normal(size=200)
    other -= jac @ np.linalg.lstsq(jac, other, rcond=None)[0]  # orthogonal to the columns
    r = jac @ rel + other
    assert free.project(r) == pytest.approx(other, abs=1e-12)
    values = free.values(r)
    assert values["a.x"] == pytest.approx(2.0 * (1 - 0.03), rel=1e-12)
    assert values["b.y"] == pytest.approx(5e-6 * (1 + 0.1), rel=1e-12)
