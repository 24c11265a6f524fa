"""The optimiser works on coordinates in a small subspace and takes the full problem's steps."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import least_squares

from lfwbatch.calibrate.fit import (
    FTOL,
    MAX_NFEV,
    XTOL,
    _Secant,
    _Subspace,
    _trust_region_pass,
    gauss_newton_step,
)

RNG = np.random.default_rng(5)
M, N = 3000, 5
A = RNG.normal(size=(M, N))
B = RNG.normal(size=M)
LOWER, UPPER = np.full(N, 0.5), np.full(N, 2.0)


def _residual(x: np.ndarray) -> np.ndarray:
    """A nonlinear residual whose minimum lies inside the bounds but off the start."""
    return A @ (x - 1.2) + 0.5 * np.sin(3.0 * A[:, :2] @ x[:2]) + 0.01 * B


def _fd(x: np.ndarray) -> np.ndarray:
    return np.column_stack([(_residual(x + 1e-6 * e) - _residual(x)) / 1e-6 for e in np.eye(N)])


def _failing(x: np.ndarray) -> np.ndarray | None:
    """The residual, but the simulation "fails" beyond x0 = 1.05 (the optimiser's way)."""
    return None if x[0] > 1.05 else _residual(x)


FAILED = np.full(M, 10.0)


def _full_pass(x: np.ndarray, fun=_residual) -> np.ndarray:
    """The reference: the same secant pass on the full m-row vectors (a failed run: the
    large residual, and no secant update)."""
    secant, seen = _Secant(x, fun(x), _fd(x)), {}

    def full(x):
        key = x.tobytes()
        if key not in seen:
            r = fun(x)
            seen[key] = FAILED if r is None else r
            if r is not None:
                secant.update(x, r)
        return seen[key]

    return least_squares(
        full, x, jac=lambda x: secant.move(x, full(x)), bounds=(LOWER, UPPER), method="trf",
        x_scale=1.0, xtol=XTOL, ftol=FTOL, gtol=1e-10, max_nfev=MAX_NFEV,
    ).x  # fmt: skip


def test_coordinates_keep_norms_gradients_and_gram_matrix_exactly():
    x = np.ones(N)
    jac, r = _fd(x), _residual(x)
    sub = _Subspace(jac, r, N + 1 + 3)
    np.testing.assert_allclose(np.linalg.norm(sub.r), np.linalg.norm(r), rtol=1e-12)
    np.testing.assert_allclose(sub.jac.T @ sub.r, jac.T @ r, rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(sub.jac.T @ sub.jac, jac.T @ jac, rtol=1e-10, atol=1e-9)
    # a new residual extends the basis: its norm and its products with the old ones are kept
    v = _residual(np.full(N, 1.5))
    c = sub.coords(v)
    assert sub.size == N + 2
    np.testing.assert_allclose(np.linalg.norm(c), np.linalg.norm(v), rtol=1e-12)
    np.testing.assert_allclose(c @ sub.r, v @ r, rtol=1e-10)
    # a vector already in the subspace adds nothing
    sub.coords(2.0 * v - r)
    assert sub.size == N + 2


@pytest.mark.parametrize("fun", [_residual, _failing], ids=["runs", "some trials fail"])
def test_a_pass_on_the_subspace_lands_where_the_full_pass_does(fun):
    x = np.ones(N)
    full = _full_pass(x, fun)
    res = _trust_region_pass(
        fun, FAILED, _Subspace(_fd(x), _residual(x), N + 1 + MAX_NFEV), x, LOWER, UPPER
    )
    assert np.max(np.abs(full - 1.0)) > 0.04  # the pass moved
    np.testing.assert_allclose(res.x, full, rtol=0, atol=1e-9)


def test_gauss_newton_step_is_the_same_in_coordinates():
    x = np.ones(N)
    jac, r = _fd(x), _residual(x)
    sub = _Subspace(jac, r, N + 1)
    step_full, gain_full = gauss_newton_step(jac, r, x, LOWER, UPPER)
    step, gain = gauss_newton_step(sub.jac, sub.r, x, LOWER, UPPER)
    np.testing.assert_allclose(step, step_full, rtol=0, atol=1e-10)
    np.testing.assert_allclose(gain, gain_full, rtol=1e-10)
