"""Spike limits whose coverage does not depend on the number of training welds.

The thesis's limit is the maximum over fault-free welds of their envelopes (Appendix 6),
times a margin. How often a new fault-free weld exceeds the maximum of n welds depends on
n: the maximum of 10 covers less of the welds' spread than the maximum of 20. For the
level detector the 3 ms persistence absorbs that; the spike detector trips on one sample,
and on the synthetic plant limits from 10 welds gave 2.3 % of fault-free welds a spike
fault (0 % from 20): short transients whose size differs from weld to weld (the step of
the servo drive where the command reaches zero, the model's and the plant's differing)
and whose aligned time jitters by some ms (where the oscillation stops), so 10 welds did
not show the size, nor the place, a new weld's transient may have.

The spike limit therefore is never below a one-sided statistical tolerance bound of the
training welds' spike envelopes, learnt from their spread (the normal tolerance limit of
Owen 1963 / ISO 16269-6 on the logarithm)::

    T(u) = exp(mean_i log D_i(u) + k(n, p, gamma) * std_i log D_i(u))

- ``D_i`` is weld i's aligned spike envelope with a running maximum over
  ``spike_jitter_points`` grid points either side (a transient that falls some points
  from the training welds' is compared with theirs, not with the quiet between them);
- ``k(n, p, gamma) = t'_gamma(n - 1, z_p sqrt(n)) / sqrt(n)`` (noncentral t): with
  confidence ``gamma`` at least a share ``p`` of fault-free welds stays under ``T`` at u,
  whatever n; for 15 signals k falls from 6.4 at n = 10 to 5.6 at 20 and 4.3 for
  n -> infinity;
- ``p = 1 - alpha / m``: the per-weld false-alarm rate ``alpha`` (``spike_false_alarm``)
  shared over the ``m`` independent tests of one weld (Bonferroni), ``m`` = monitored
  signals x grid points / (2 x jitter + 1).

The limit used is ``max(spike_margin x maximum over welds, T)``: the thesis's envelope
stays where it is higher (it is never lowered), and where few welds under-cover the
spread the tolerance bound takes over. A bin where a weld's envelope is 0 (lost data)
leaves that weld out of the bin's statistics; fewer than 3 welds give no bound there.
"""

from __future__ import annotations

import math
from functools import lru_cache
from statistics import NormalDist

import numpy as np

from lfwbatch.dsp.running import running_max
from lfwbatch.errors import LimitsError

_ERF = np.frompyfunc(math.erf, 1, 1)


@lru_cache(maxsize=256)
def tolerance_factor(n: int, coverage: float, confidence: float) -> float:
    """One-sided normal tolerance factor k [1]: mean + k std of ``n`` samples lies above a
    share ``coverage`` of the population with probability ``confidence``.

    ``k = t / sqrt(n)`` with ``t`` the ``confidence`` quantile of the noncentral t
    distribution (``n - 1`` degrees of freedom, noncentrality ``z_coverage sqrt(n)``),
    computed here rather than by scipy.special, whose import would cost every diagnosing
    process 0.4 s of CPU: within 4e-12 of ``scipy.special.nctdtrit`` (a test).
    """
    if n < 2 or not (0 < coverage < 1 and 0 < confidence < 1):
        raise LimitsError(
            f"tolerance factor needs n >= 2 and coverage, confidence in (0, 1); "
            f"got {n}, {coverage}, {confidence}"
        )
    nc = NormalDist().inv_cdf(coverage) * math.sqrt(n)
    return _noncentral_t_quantile(n - 1, nc, confidence) / math.sqrt(n)


def _noncentral_t_quantile(df: int, nc: float, probability: float) -> float:
    """t with P(T <= t) = ``probability`` for T = (Z + nc) / sqrt(V / df), V ~ chi2(df).

    P(T <= t) = E[Phi(t sqrt(u) - nc)] over u = V / df, integrated by the trapezoidal rule
    in x = log u (1201 points over +-40 standard deviations of x, at most [-30, 6]), and
    solved for t by regula falsi (Illinois) on a bracket.
    """
    half = df / 2.0
    spread = 40.0 * math.sqrt(2.0 / df)
    x = np.linspace(-min(30.0, spread), min(6.0, spread), 1201)
    weight = np.exp(half * math.log(half) + half * x - half * np.exp(x) - math.lgamma(half))
    weight /= np.trapezoid(weight, x)
    root_u = np.exp(x / 2.0)

    def excess(t: float) -> float:
        phi = 0.5 * (1.0 + _ERF((t * root_u - nc) / math.sqrt(2.0)).astype(np.float64))
        return float(np.trapezoid(phi * weight, x)) - probability

    a, b = nc, 1.5 * abs(nc) + 5.0
    fa, fb = excess(a), excess(b)
    while fa > 0:
        a -= abs(a) + 1.0
        fa = excess(a)
    while fb < 0:
        b += abs(b) + 1.0
        fb = excess(b)
    c = b
    for _ in range(200):
        c = b - fb * (b - a) / (fb - fa)
        fc = excess(c)
        if abs(fc) < 1e-14 or abs(b - a) < 1e-13 * max(1.0, abs(c)):
            break
        if fc * fb < 0:
            a, fa = b, fb
        else:
            fa /= 2.0
        b, fb = c, fc
    return c


def independent_tests(n_signals: int, grid_size: int, jitter_points: int) -> int:
    """Independent spike tests of one weld: signals x grid windows of 2 x jitter + 1 points."""
    return max(1, n_signals) * max(1, -(-grid_size // (2 * jitter_points + 1)))


def tolerance_bound(
    envelopes: np.ndarray,
    n_tests: int,
    false_alarm: float,
    confidence: float,
    jitter_points: int,
) -> np.ndarray:
    """Tolerance bound ``T`` [envelope unit] of welds' aligned envelopes ``(n_welds, points)``.

    ``n_tests`` independent tests per weld share the per-weld false-alarm rate
    ``false_alarm`` [1]; ``confidence`` [1] is gamma; ``jitter_points`` the running
    maximum's reach either side [grid points]. 0 where fewer than 3 welds have a value.
    """
    e = np.asarray(envelopes, dtype=np.float64)
    if e.ndim != 2:
        raise LimitsError(f"tolerance bound needs (welds, points) envelopes, got shape {e.shape}")
    width = 2 * jitter_points + 1
    dilated = np.stack([running_max(row, width, before=jitter_points) for row in e])
    valid = np.isfinite(dilated) & (dilated > 0)
    logs = np.log(np.where(valid, dilated, 1.0))
    count = valid.sum(axis=0)
    used = np.maximum(count, 1)
    mean = np.where(valid, logs, 0.0).sum(axis=0) / used
    var = np.where(valid, (logs - mean) ** 2, 0.0).sum(axis=0) / np.maximum(count - 1, 1)
    coverage = 1.0 - false_alarm / n_tests
    k = np.zeros(e.shape[1])
    for n in np.unique(count[count >= 3]):
        k[count == n] = tolerance_factor(int(n), coverage, confidence)
    return np.where(count >= 3, np.exp(mean + k * np.sqrt(var)), 0.0)
