"""The growth model of the flow difference and the forecast of its limit crossing.

**Model.** Over the welds since the last service, the baseline-relative flow difference
``y(t)`` (t = weld index in the segment) is fitted by robust least squares (Huber weights,
iteratively reweighted) with one of

- ``linear``: ``a + b t``: steady wear (Archard: wear proportional to the flow passed);
- ``quadratic``: ``a + b t + c t^2`` with ``c > 0``: accelerating wear. Erosion opens the
  clearances, larger clearances pass more flow, more flow erodes faster, so wear often
  accelerates; the quadratic is the second-order Taylor expansion of any smooth
  accelerating growth (exponential, power law) about the data, linear in its parameters so
  the fit and its bootstrap are fast and never diverge. An exponential fitted to a short
  noisy history is not used: its extrapolation explodes on a little noise.

each either from the first weld or from an **onset** (flat before it, the growth after:
the common shape of wear, which starts once clearances have opened; the onset is searched
on a grid and counted as one more parameter in BIC), plus, for each CUSUM alarm (:func:`lfwbatch.predict.trend.cusum`), an optional step
``d H(t - change)``. Terms are chosen by BIC: the quadratic only when it improves on the
line and bends upward (a decelerating fit would promise a crossing that never comes: an
optimistic extrapolation we refuse), a step only when it improves BIC by at least
:data:`STEP_BIC_GAIN` (strong evidence) and is at least :data:`STEP_MIN_SCALE` residual
scales high, so a gradual trend that the smooth model follows imperfectly is not cut into
steps.

**Forecast.** The first weld after the latest where the fitted curve reaches the limit;
its interval from a seeded moving-block bootstrap of the residuals (blocks of one trend
window, because welds of a blisk share conditions): each replicate is refitted with the
same terms, and the 10th and 90th percentiles of the replicates' crossings are the
interval (an 80 % interval; a replicate that never crosses within :data:`MAX_AHEAD` x the
segment's length counts as "later than any"). The forecast is **confident** when at
least 90 % of the replicates cross and the fitted rate of growth at the latest weld is
positive in at least 95 % of them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lfwbatch.predict.trend import Alarm

#: BIC improvement a step must bring to be kept [1].
STEP_BIC_GAIN = 10.0
#: Smallest step kept [robust residual scales of the fit without it].
STEP_MIN_SCALE = 5.0
#: Most steps in one segment's model.
MAX_STEPS = 3
#: Huber tuning constant [robust standard deviations of the residuals].
HUBER_C = 1.345
IRLS_ITERATIONS = 6
#: Values (replicates x welds) of the bootstrap refitted in one batch: 2 MiB per array of
#: the IRLS, a few of them alive at once, whatever the segment's length.
BATCH_VALUES = 1 << 18
#: Onset positions tried for the "onset +" models.
ONSET_GRID = 40
#: Crossings searched up to this many times the segment's length ahead [1].
MAX_AHEAD = 4.0
INTERVAL_PERCENTILES = (10.0, 90.0)
CONFIDENT_CROSSING_FRACTION = 0.9
CONFIDENT_GROWTH_FRACTION = 0.95


@dataclass(frozen=True)
class ForecastSettings:
    """``bootstrap``: number of replicates; ``seed``: their random seed; ``block``: welds
    per bootstrap block."""

    bootstrap: int = 200
    seed: int = 0
    block: int = 24


@dataclass(frozen=True)
class Fit:
    """A fitted growth model on positions ``t`` of a segment: ``model`` ("linear" or
    "quadratic"), the step positions kept, the coefficients and the residual scale."""

    model: str
    steps: tuple[int, ...]
    coef: np.ndarray
    scale: float
    t_scale: float
    onset: float | None = None

    def design(self, t: np.ndarray) -> np.ndarray:
        return _design(np.asarray(t, dtype=float), self.model, self.steps, self.t_scale, self.onset)

    def predict(self, t: np.ndarray) -> np.ndarray:
        return self.design(t) @ self.coef

    def rate(self, t: float) -> float:
        """dy/dt at ``t`` [unit of y per weld]."""
        if self.onset is not None and t <= self.onset:
            return 0.0
        h = t if self.onset is None else t - self.onset
        b = self.coef[1] / self.t_scale
        if self.model == "quadratic":
            b += 2.0 * self.coef[2] * h / self.t_scale**2
        return float(b)

    @property
    def name(self) -> str:
        """The model in words: ``linear``, ``quadratic``, ``onset at weld N + linear``, ..."""
        return (
            self.model if self.onset is None else f"onset at weld {self.onset:.0f} + {self.model}"
        )


def _design(
    t: np.ndarray, model: str, steps: tuple[int, ...], t_scale: float, onset: float | None = None
) -> np.ndarray:
    u = (t if onset is None else np.maximum(t - onset, 0.0)) / t_scale
    cols = [np.ones_like(u), u]
    if model == "quadratic":
        cols.append(u * u)
    cols.extend((t >= s).astype(float) for s in steps)
    return np.column_stack(cols)


def _robust_lstsq(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Huber IRLS of each row of ``y`` (rows x n; a bootstrap's replicates) on the one
    design ``x`` (n x p): (coefficients, rows x p; residual scales, rows; weights, rows x n).
    The rows are fitted together: ordinary least squares for all of them in one ``lstsq``,
    then each reweighted step from its p x p normal equations, solved by pseudo-inverse
    (a rank-deficient design gets lstsq's minimum-norm answer). The designs here have
    condition numbers up to about 1e4 (a late onset leaves its column small), so squaring
    it in the normal equations leaves about 8 digits: the coefficients agree with a
    row-by-row lstsq to 1e-8 of the largest (``tests/predict/test_forecast.py``; 1e-10
    measured)."""
    coef = np.linalg.lstsq(x, y.T, rcond=None)[0].T
    scale = np.ones(y.shape[0])
    w = np.ones_like(y)
    n, p = x.shape
    outer = (x[:, :, None] * x[:, None, :]).reshape(n, p * p)  # each row's x x^T
    for _ in range(IRLS_ITERATIONS):
        r = y - coef @ x.T
        mad = np.median(np.abs(r - np.median(r, axis=1, keepdims=True)), axis=1)
        scale = np.maximum(1.4826 * mad, 1e-12)
        a = np.abs(r) / (HUBER_C * scale[:, None])
        w = np.where(a <= 1.0, 1.0, 1.0 / np.maximum(a, 1e-12))
        normal = (w @ outer).reshape(-1, p, p)  # X^T W X of every row, one product
        coef = np.einsum("bpq,bq->bp", np.linalg.pinv(normal), (w * y) @ x)
    return coef, scale, w


def _bic(x: np.ndarray, y: np.ndarray, coef: np.ndarray, w: np.ndarray) -> float:
    n, p = x.shape
    rss = float(np.sum(w * (y - x @ coef) ** 2)) / max(float(np.mean(w)), 1e-12)
    return n * np.log(max(rss / n, 1e-300)) + p * np.log(n)


def _fit(t, y, model, steps, t_scale, onset=None) -> tuple[Fit, float]:
    x = _design(t, model, steps, t_scale, onset)
    coef, scale, w = (v[0] for v in _robust_lstsq(x, y[None, :]))
    extra = 0.0 if onset is None else np.log(t.size)  # the onset is one more parameter
    return Fit(model, steps, coef, scale, t_scale, onset), _bic(x, y, coef, w) + extra


def _best_onset(
    t: np.ndarray, y: np.ndarray, model: str, t_scale: float, steps: tuple[int, ...] = ()
) -> float:
    """The onset (on a grid of :data:`ONSET_GRID` positions in the inner 90 % of the data)
    with the least squared error of ``model`` growing from it, by ordinary least squares."""
    lo, hi = np.quantile(t, [0.05, 0.95])
    best, best_rss = float(lo), np.inf
    for onset in np.linspace(lo, hi, ONSET_GRID):
        x = _design(t, model, steps, t_scale, float(onset))
        rss = float(np.sum((y - x @ np.linalg.lstsq(x, y, rcond=None)[0]) ** 2))
        if rss < best_rss:
            best, best_rss = float(onset), rss
    return best


def _locate(t: np.ndarray, y: np.ndarray, fit: Fit, alarm: Alarm) -> int | None:
    """Where in [change, alarm] of a CUSUM alarm a step fits ``y`` best (least squares on
    top of ``fit``'s terms), as a position in ``t``; None when outside the data's inner part."""
    lo, hi = int(alarm.change), int(alarm.alarm)
    inside = [s for s in range(lo, hi + 1) if t.min() + 2 < s <= t.max() - 2]
    if not inside:
        return None
    x0 = _design(t, fit.model, fit.steps, fit.t_scale, fit.onset)
    best, best_rss = None, np.inf
    for s in inside:
        x = np.column_stack([x0, (t >= s).astype(float)])
        rss = float(np.sum((y - x @ np.linalg.lstsq(x, y, rcond=None)[0]) ** 2))
        if rss < best_rss:
            best, best_rss = s, rss
    return best


def _smooth(t: np.ndarray, y: np.ndarray, steps: tuple[int, ...], t_scale: float):
    """The best smooth part (line or upward quadratic, from the first weld or an onset)
    with ``steps`` kept: (fit, BIC)."""
    best, best_bic = _fit(t, y, "linear", steps, t_scale)
    for model in ("linear", "quadratic") if t.size >= 12 else ():
        for onset in (None, _best_onset(t, y, model, t_scale, steps)):
            if model == "linear" and onset is None:
                continue
            fit, bic = _fit(t, y, model, steps, t_scale, onset)
            if bic < best_bic and (model == "linear" or fit.coef[2] > 0):
                best, best_bic = fit, bic
    return best, best_bic


def fit_growth(t: np.ndarray, y: np.ndarray, alarms: list[Alarm] = ()) -> Fit:
    """Choose and fit the growth model of ``y`` at positions ``t`` (see module docstring):
    the smooth part, then steps at CUSUM alarms one at a time, then the smooth part again
    around the steps kept."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    t_scale = max(float(t.max() - t.min()), 1.0)
    best, best_bic = _smooth(t, y, (), t_scale)
    candidates = sorted({_locate(t, y, best, a) for a in alarms} - {None})
    while len(best.steps) < MAX_STEPS and candidates:
        trials = []
        for c in candidates:
            steps = tuple(sorted((*best.steps, c)))
            fit, bic = _fit(t, y, best.model, steps, t_scale, best.onset)
            height = abs(fit.coef[fit.coef.size - len(steps) + steps.index(c)])
            trials.append((bic, fit, height))
        i = int(np.argmin([b for b, _, _ in trials]))
        bic, fit, height = trials[i]
        if best_bic - bic < STEP_BIC_GAIN or height < STEP_MIN_SCALE * fit.scale:
            break
        if fit.model == "quadratic" and fit.coef[2] <= 0:
            break
        best, best_bic = fit, bic
        candidates.pop(i)
    if best.steps:
        best, _ = _smooth(t, y, best.steps, t_scale)
    return best


def crossing(fit: Fit, limit: float, after: float, horizon: float) -> float | None:
    """The first position ``t`` > ``after`` (up to ``after + horizon``) where the fitted
    curve reaches ``limit`` from below, to a tenth of a weld; None if it does not."""
    grid = np.arange(after, after + horizon + 1.0, 1.0)
    values = fit.predict(grid)
    above = np.nonzero(values >= limit)[0]
    if above.size == 0:
        return None
    i = int(above[0])
    if i == 0:
        return float(after)
    # linear interpolation between the last weld below and the first above
    v0, v1 = values[i - 1], values[i]
    return float(grid[i - 1] + (limit - v0) / (v1 - v0))


@dataclass(frozen=True)
class Forecast:
    """Where the flow difference reaches the limit, in segment positions [welds]:
    ``weld`` (None when the fit never reaches it), ``low``/``high`` (the 80 % interval;
    ``high`` None when more than 10 % of the replicates never cross), ``confident``, and
    the fit."""

    weld: float | None
    low: float | None
    high: float | None
    confident: bool
    fit: Fit
    crossing_fraction: float
    growth_fraction: float


def _blocks(n: int, block: int, rng: np.random.Generator) -> np.ndarray:
    """Moving-block bootstrap indices of length ``n``."""
    block = max(1, min(block, n))
    starts = rng.integers(0, n - block + 1, size=-(-n // block))
    return np.concatenate([np.arange(s, s + block) for s in starts])[:n]


def forecast(
    t: np.ndarray,
    y: np.ndarray,
    limit: float,
    alarms: list[Alarm] = (),
    settings: ForecastSettings | None = None,
) -> Forecast:
    """Fit the growth model of ``y`` (positions ``t``) and forecast its crossing of ``limit``
    after the last position, with the bootstrap interval (see module docstring)."""
    settings = settings or ForecastSettings()
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    fit = fit_growth(t, y, alarms)
    now = float(t.max())
    ahead = MAX_AHEAD * max(now - float(t.min()), 1.0)
    point = crossing(fit, limit, now, ahead)
    fitted = fit.predict(t)
    resid = y - fitted
    rng = np.random.default_rng(settings.seed)
    x = fit.design(t)
    hits: list[float] = []
    growing = 0
    coefs = []
    rows = max(1, BATCH_VALUES // t.size)  # replicates refitted together
    for start in range(0, settings.bootstrap, rows):
        count = min(rows, settings.bootstrap - start)
        y_b = np.array([fitted + resid[_blocks(t.size, settings.block, rng)] for _ in range(count)])
        coefs.extend(_robust_lstsq(x, y_b)[0])
    for coef in coefs:
        rep = Fit(fit.model, fit.steps, coef, fit.scale, fit.t_scale, fit.onset)
        growing += rep.rate(now) > 0
        c = crossing(rep, limit, now, ahead)
        hits.append(np.inf if c is None else c)
    n = max(settings.bootstrap, 1)
    h = np.asarray(hits) if hits else np.asarray([np.inf if point is None else point])
    lo, hi = np.percentile(h, INTERVAL_PERCENTILES, method="inverted_cdf")  # no inf - inf
    frac_cross = float(np.mean(np.isfinite(h)))
    frac_grow = growing / n
    confident = (
        point is not None
        and frac_cross >= CONFIDENT_CROSSING_FRACTION
        and frac_grow >= CONFIDENT_GROWTH_FRACTION
    )
    return Forecast(
        weld=point,
        low=float(lo) if np.isfinite(lo) else None,
        high=float(hi) if np.isfinite(hi) else None,
        confident=bool(confident),
        fit=fit,
        crossing_fraction=frac_cross,
        growth_fraction=float(frac_grow),
    )
