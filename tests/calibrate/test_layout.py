"""The per-weld layout of x: finite-difference columns and the profiled shared block."""

from __future__ import annotations

import numpy as np

from lfwbatch.batch.simulate import SimulateOptions
from lfwbatch.calibrate.evaluate import Evaluation
from lfwbatch.calibrate.fit import Evaluator, jacobian
from lfwbatch.calibrate.layout import Layout, weld_mean
from lfwbatch.calibrate.parameters import Parameter

RNG = np.random.default_rng(11)
ROWS = (30, 40, 50)  # three welds of different lengths


def _params() -> list[Parameter]:
    def p(name: str, prior: float) -> Parameter:
        return Parameter(name, prior, prior / 2, prior * 2, "1", "1", 1.0)

    return [p("weld.mu_max", 0.55), p("fluid.bulk_modulus", 9e8), p("weld.v0", 0.05)]


class _Linear(Evaluator):
    """Weld w's residual is A_w @ (its values / scales): a known exact Jacobian."""

    def __init__(self, lay: Layout, mats: list[np.ndarray]) -> None:
        blocks, start = [], 0
        for n in ROWS:
            blocks.append(slice(start, start + n))
            start += n
        super().__init__(["a", "b", "c"], lay.problem(SimulateOptions()), blocks=tuple(blocks))
        self.lay, self.mats = lay, mats
        self.trials = 0

    def evaluate(self, xs):
        self.trials += len(xs)
        out = []
        for x in xs:
            row = []
            for w, a in enumerate(self.mats):
                v = self.problem.values(np.asarray(x), w)
                z = np.array([v[p.name] / p.scale for p in self.lay.params])
                row.append(Evaluation((0, w), "abc"[w], a @ z))
            out.append(row)
        return out


def test_per_weld_columns_are_each_welds_own_rows_and_shared_ones_span_all():
    lay = Layout.of(_params(), 3)
    assert [p.name for p in lay.params] == ["fluid.bulk_modulus", "weld.mu_max", "weld.v0"]
    mats = [RNG.normal(size=(n, 3)) for n in ROWS]
    ev = _Linear(lay, mats)
    x = lay.x({})
    lo, hi = lay.bounds()
    r0 = np.concatenate([e.residual for e in ev.evaluate([x])[0]])
    ev.trials = 0
    jac = jacobian(ev, x, r0, lo, hi)
    expected = np.zeros((sum(ROWS), 1 + 2 * 3))
    for w, (a, b) in enumerate(zip(mats, ev.blocks, strict=True)):
        expected[b, 0] = a[:, 0]
        expected[b, 1 + w] = a[:, 1]  # mu_max of weld w
        expected[b, 4 + w] = a[:, 2]  # v0 of weld w
    np.testing.assert_allclose(jac, expected, rtol=1e-6, atol=1e-9)
    assert ev.trials == 3  # one for the shared parameter, one per per-weld name


def test_profiled_shared_columns_give_the_shared_block_of_the_full_covariance():
    lay = Layout.of(_params(), 3)
    blocks = [slice(0, 30), slice(30, 70), slice(70, 120)]
    jac = np.zeros((120, 7))
    for w, b in enumerate(blocks):
        jac[b, 0] = RNG.normal(size=b.stop - b.start)
        jac[b, [1 + w, 4 + w]] = RNG.normal(size=(b.stop - b.start, 2))
        jac[b, 0] += 0.5 * jac[b, 1 + w]  # the shared column leans on the per-weld ones
    full = np.linalg.inv(jac.T @ jac)[0, 0]  # Schur complement: the shared block
    prof = lay.profiled(jac[:, :1], jac, blocks)
    np.testing.assert_allclose(1.0 / float(prof[:, 0] @ prof[:, 0]), full, rtol=1e-10)


def test_weld_mean_interval_is_students_t():
    mean, half = weld_mean(np.array([1.0, 1.1, 0.9, 1.0]))
    assert mean == 1.0
    np.testing.assert_allclose(half, 3.182446305284263 * np.std([1.0, 1.1, 0.9, 1.0], ddof=1) / 2)
