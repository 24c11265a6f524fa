"""Compiled sine fits of many rows: three-parameter linear fits and the four-parameter
Gauss-Newton fit (IEEE 1057) of :mod:`lfwbatch.metrics.sine`.

Each row is fitted in one pass over its samples per iteration, with no temporaries: the
sines of the row's angular frequency ω [rad/s] (on a uniform grid by angle addition over
blocks of :data:`BLOCK` samples, cos and sin called 2·(n/64 + 64) times instead of 2·n),
the sums of the column-scaled normal equations, then the residual. The sines are kept
between rows that share a frequency (the validation's rows of one phase start at the
weld's set point). Time ``t`` [s] is centred on the segment (better conditioned); ``step``
[s] is its spacing when it is a uniform grid, else 0.
"""

from __future__ import annotations

import math

import numpy as np

from lfwbatch.sim.numba_cache import numba_module

nb = numba_module()

#: Gauss-Newton stops when the frequency step is below this fraction of one bin (1/T).
STEP_TOL = 1e-10
#: ... or below this fraction of the frequency's standard error (noisy or imperfect sine).
SE_TOL = 1e-3
MAX_ITER = 40
#: Samples per block of the angle-addition sines.
BLOCK = 64
#: An amplitude below this fraction of the signal's largest magnitude counts as zero.
ZERO_AMPLITUDE = 1e-10
#: The residual's sum of squares is taken from the normal equations (no pass over the
#: samples) unless it is below this fraction of the signal's (then summed per sample, so
#: that its relative error stays below about 1e-11).
EXPAND_MIN = 1e-4

_TWO_PI = 2.0 * math.pi


@nb.njit(cache=True)
def _fill_sines(w, t, step, c, s, cl, sl):
    """``c``, ``s`` ← cos ωt, sin ωt (``w`` = ω [rad/s]); on a uniform grid (``step`` > 0,
    at least 4 blocks) ``t[0] + j·step`` by angle addition, within a few ulp of the direct
    values (whose arguments carry the same rounding, ~1e-16 of ωt)."""
    n = t.size
    if step > 0.0 and n >= 4 * BLOCK:
        ws = w * step
        for j in range(BLOCK):
            cl[j] = math.cos(ws * j)
            sl[j] = math.sin(ws * j)
        wt0, wb = w * t[0], ws * BLOCK
        for k in range((n + BLOCK - 1) // BLOCK):
            ch, sh = math.cos(wt0 + wb * k), math.sin(wt0 + wb * k)
            base = k * BLOCK
            for j in range(min(BLOCK, n - base)):
                c[base + j] = ch * cl[j] - sh * sl[j]
                s[base + j] = sh * cl[j] + ch * sl[j]
    else:
        for i in range(n):
            c[i] = math.cos(w * t[i])
            s[i] = math.sin(w * t[i])


@nb.njit(cache=True)
def _solve_scaled(g, rhs, m, inv, coef):
    """``coef`` ← the solution of the ``m``×``m`` normal equations ``g·coef = rhs``, column-
    scaled (a handful of terms near-orthogonal over many cycles), and ``inv`` ← the scaled
    matrix's inverse (Gauss-Jordan, partial pivoting). False, ``coef`` NaN, when singular
    (a column of zeros included)."""
    scale = np.empty(m)
    work = np.empty((m, 2 * m))
    for i in range(m):
        scale[i] = math.sqrt(g[i, i])
        if not scale[i] > 0.0:
            coef[:m] = np.nan
            return False
    for i in range(m):
        for j in range(m):
            work[i, j] = g[i, j] / (scale[i] * scale[j])
            work[i, m + j] = 1.0 if i == j else 0.0
    for p in range(m):
        best = p
        for i in range(p + 1, m):
            if abs(work[i, p]) > abs(work[best, p]):
                best = i
        if work[best, p] == 0.0 or not math.isfinite(work[best, p]):
            coef[:m] = np.nan
            return False
        for j in range(2 * m):
            work[p, j], work[best, j] = work[best, j], work[p, j]
        pivot = work[p, p]
        for j in range(2 * m):
            work[p, j] /= pivot
        for i in range(m):
            if i != p and work[i, p] != 0.0:
                factor = work[i, p]
                for j in range(2 * m):
                    work[i, j] -= factor * work[p, j]
    for i in range(m):
        total = 0.0
        for j in range(m):
            inv[i, j] = work[i, m + j]
            total += inv[i, j] * (rhs[j] / scale[j])
        coef[i] = total / scale[i]
    return True


@nb.njit(cache=True)
def linear_fits(t, x, f_hz, step, coefs, rss):
    """Per row ``k`` of ``x`` (rows × samples at times ``t`` [s]): ``coefs[k]`` ← (a, b, c)
    of ``a·cos ωt + b·sin ωt + c`` at ω = 2π·``f_hz[k]`` and ``rss[k]`` ← its residual sum
    of squares [x²] (an ``rss`` of no length: not wanted, one pass less); NaN where
    ``f_hz[k]`` is not finite or the fit is singular. The normal equations as
    :func:`gauss_newton`'s first three columns (summed over the pairs ±t on a centred
    uniform grid)."""
    paired, tt, t2_sum = _grid(t, step)
    h = tt.size
    c, s, cl, sl = np.empty(h), np.empty(h), np.empty(BLOCK), np.empty(BLOCK)
    xp, xm, sums = np.empty(h), np.empty(h), np.empty(12)
    g, inv, rhs, coef = np.empty((4, 4)), np.empty((4, 4)), np.empty(4), np.empty(4)
    last_w = math.nan
    for k in range(x.shape[0]):
        coefs[k, :] = np.nan
        if rss.size:
            rss[k] = np.nan
        if not math.isfinite(f_hz[k]):
            continue
        w = _TWO_PI * f_hz[k]
        if w != last_w:
            _fill_sines(w, tt, step, c, s, cl, sl)
            last_w = w
        xk = x[k]
        if paired:
            xp_sum = _pair_halves(xk, xp, xm)
            _pair_sums(tt, c, s, xp, xm, t2_sum, xp_sum, sums)
            _pair_normal(sums, xk, 0.0, 0.0, g, rhs)
        else:
            _sample_normal(t, c, s, xk, 0.0, 0.0, g, rhs)
        _solve_scaled(g, rhs, 3, inv, coef)
        coefs[k, :] = coef[:3]
        if rss.size:
            coef[3] = 0.0
            rss[k] = _residual_sum(t, tt, c, s, xk, 0.0, 0.0, coef, paired)


@nb.njit(cache=True)
def gauss_newton(t, x, start_hz, seed_hz, span_hz, step, freq, iterations):
    """IEEE 1057 four-parameter fit of each row of ``x`` from ``start_hz`` [Hz]:
    ``freq[k]`` ← the frequency [Hz] (NaN where it fails: no oscillation, a singular
    design, a step out of ``seed_hz[k]`` ± ``span_hz`` or no convergence in
    :data:`MAX_ITER` iterations) and ``iterations[k]`` ← the Gauss-Newton iterations made.
    A row stops when its frequency step is below :data:`STEP_TOL` of ``span_hz`` (one bin)
    or below :data:`SE_TOL` of its frequency's standard error.

    Each iteration solves the normal equations of the design (cos ωt, sin ωt, 1, and
    ∂/∂ω = t·(b cos ωt − a sin ωt) at the last a, b). On a uniform grid centred on 0 the
    samples pair up at ±t, where cos is even and sin odd: the sums then take half the
    sines and factor out a and b (:func:`_pair_sums`)."""
    n = t.size
    paired, tt, t2_sum = _grid(t, step)
    h = tt.size
    c, s, cl, sl = np.empty(h), np.empty(h), np.empty(BLOCK), np.empty(BLOCK)
    xp, xm, sums = np.empty(h), np.empty(h), np.empty(12)
    g, inv, rhs, coef = np.empty((4, 4)), np.empty((4, 4)), np.empty(4), np.empty(4)
    floor = _TWO_PI * span_hz * STEP_TOL
    dof = max(n - 4, 1)
    last_w = math.nan
    for k in range(x.shape[0]):
        freq[k] = np.nan
        iterations[k] = 0
        xk = x[k]
        scale = xx = xp_sum = 0.0
        for i in range(n):
            scale = max(scale, abs(xk[i]))
            xx += xk[i] * xk[i]
        if paired:
            xp_sum = _pair_halves(xk, xp, xm)
        w = _TWO_PI * start_hz[k]
        a = b = math.nan
        for it in range(MAX_ITER + 1):
            if w != last_w:
                _fill_sines(w, tt, step, c, s, cl, sl)
                last_w = w
            if paired:
                _pair_sums(tt, c, s, xp, xm, t2_sum, xp_sum, sums)
            if it == 0:  # the linear fit at the start, then whether there is a sine at all
                if paired:
                    _pair_normal(sums, xk, 0.0, 0.0, g, rhs)
                else:
                    _sample_normal(t, c, s, xk, 0.0, 0.0, g, rhs)
                _solve_scaled(g, rhs, 3, inv, coef)
                a, b = coef[0], coef[1]
                if not (scale > 0.0 and math.hypot(a, b) > ZERO_AMPLITUDE * scale):
                    break
                continue
            iterations[k] = it
            if paired:
                _pair_normal(sums, xk, a, b, g, rhs)
            else:
                _sample_normal(t, c, s, xk, a, b, g, rhs)
            if not _solve_scaled(g, rhs, 4, inv, coef):
                break
            total = xx  # the residual's sum of squares, expanded: x·x − 2 coef·rhs + coefᵀ·g·coef
            for i in range(4):
                total -= 2.0 * coef[i] * rhs[i]
                for j in range(4):
                    total += coef[i] * g[i, j] * coef[j]
            if total < EXPAND_MIN * xx:  # too much cancellation: summed sample by sample
                total = _residual_sum(t, tt, c, s, xk, a, b, coef, paired)
            var = total / dof * inv[3, 3]  # NaN stays NaN (then the row goes on)
            se_w = math.sqrt(0.0 if var < 0.0 else var) / math.sqrt(g[3, 3])
            tol = SE_TOL * se_w
            a, b, dw = coef[0], coef[1], coef[3]
            w = w + dw
            f = w / _TWO_PI
            if not math.isfinite(f) or abs(f - seed_hz[k]) > span_hz:
                break
            if abs(dw) <= (floor if tol < floor else tol):
                freq[k] = f
                break


@nb.njit(cache=True)
def _grid(t, step):
    """(whether the samples pair up at ±t: a uniform grid (``step`` > 0) centred on 0; the
    times [s] the sines are taken at: the positive half of ``t`` if so, else ``t``; Σt² over
    them [s²])."""
    n = t.size
    paired = step > 0.0 and _centred(t)
    tt = t[n - n // 2 :] if paired else t
    t2_sum = 0.0
    for tq in tt:
        t2_sum += tq * tq
    return paired, tt, t2_sum


@nb.njit(cache=True)
def _centred(t):
    """Whether the times pair up exactly at ±t (``t[i] == −t[n−1−i]``)."""
    n = t.size
    for i in range(n // 2 + 1):  # noqa: SIM110 (a loop numba compiles)
        if t[i] != -t[n - 1 - i]:
            return False
    return True


@nb.njit(cache=True)
def _pair_sums(tp, c, s, xp, xm, t2_sum, xp_sum, sums):
    """``sums`` ← over the pairs ±t (``tp`` > 0, the sines at +t, ``xp``/``xm`` the sum
    and difference of x at +t and −t): Σc², Σc, Σs², Σt·c·s, Σt·s, Σt²c², Σt²s², Σc·xp,
    Σs·xm, Σt·c·xm, Σt·s·xp, Σxp. Σs² and Σt²s² from c² + s² = 1 (``t2_sum`` = Σt²) and
    Σxp given (``xp_sum``): nine sums in the loop, which fit the registers (twelve ran
    1.6-1.9× slower)."""
    s0 = s1 = s3 = s4 = s5 = s7 = s8 = s9 = s10 = 0.0
    for q in range(tp.size):
        ci, si = c[q], s[q]
        tc, ts = tp[q] * ci, tp[q] * si
        s0 += ci * ci
        s1 += ci
        s3 += tc * si
        s4 += ts
        s5 += tc * tc
        s7 += ci * xp[q]
        s8 += si * xm[q]
        s9 += tc * xm[q]
        s10 += ts * xp[q]
    sums[0], sums[1], sums[2], sums[3], sums[4] = s0, s1, tp.size - s0, s3, s4
    sums[5], sums[6], sums[7], sums[8], sums[9] = s5, t2_sum - s5, s7, s8, s9
    sums[10], sums[11] = s10, xp_sum


@nb.njit(cache=True)
def _pair_normal(sums, xk, a, b, g, rhs):
    """``g``, ``rhs`` ← the normal equations of the row ``xk`` from its :func:`_pair_sums`
    (and its sample at t = 0 when it has an odd number): with d = t·(b c − a s),
    d(±t) = ±t·(b c ∓ a s), so Σc·s = Σs = 0, Σc·d = −2a Σt·c·s, Σs·d = 2b Σt·c·s,
    Σd = −2a Σt·s, Σd² = 2(b² Σt²c² + a² Σt²s²) and Σd·x = b Σt·c·xm − a Σt·s·xp."""
    n = xk.size
    odd = float(n - 2 * (n // 2))
    x_mid = xk[n // 2] if odd else 0.0
    g[0, 0], g[0, 1], g[0, 2] = 2.0 * sums[0] + odd, 0.0, 2.0 * sums[1] + odd
    g[1, 1], g[1, 2], g[2, 2] = 2.0 * sums[2], 0.0, float(n)
    g[0, 3], g[1, 3], g[2, 3] = -2.0 * a * sums[3], 2.0 * b * sums[3], -2.0 * a * sums[4]
    g[3, 3] = 2.0 * (b * b * sums[5] + a * a * sums[6])
    for i in range(4):
        for j in range(i):
            g[i, j] = g[j, i]
    rhs[0], rhs[1], rhs[2] = sums[7] + odd * x_mid, sums[8], sums[11] + odd * x_mid
    rhs[3] = b * sums[9] - a * sums[10]


@nb.njit(cache=True)
def _pair_halves(xk, xp, xm):
    """``xp``, ``xm`` ← the sum and the difference of ``xk`` at +t and at −t (pairs from
    the centre out to the ends); returns Σxp."""
    n, h = xk.size, xp.size
    total = 0.0
    for q in range(h):
        xp[q] = xk[n - h + q] + xk[h - 1 - q]
        xm[q] = xk[n - h + q] - xk[h - 1 - q]
        total += xp[q]
    return total


@nb.njit(cache=True)
def _sample_normal(t, c, s, xk, a, b, g, rhs):
    """``g``, ``rhs`` ← the normal equations summed sample by sample (any grid)."""
    g00 = g01 = g02 = g03 = g11 = g12 = g13 = g23 = g33 = 0.0
    r0 = r1 = r2 = r3 = 0.0
    for i in range(t.size):
        ci, si, xi = c[i], s[i], xk[i]
        di = t[i] * (b * ci - a * si)
        g00 += ci * ci
        g01 += ci * si
        g02 += ci
        g03 += ci * di
        g11 += si * si
        g12 += si
        g13 += si * di
        g23 += di
        g33 += di * di
        r0 += ci * xi
        r1 += si * xi
        r2 += xi
        r3 += di * xi
    g[0, 0], g[0, 1], g[0, 2], g[0, 3] = g00, g01, g02, g03
    g[1, 1], g[1, 2], g[1, 3], g[2, 2], g[2, 3], g[3, 3] = g11, g12, g13, t.size, g23, g33
    for i in range(4):
        for j in range(i):
            g[i, j] = g[j, i]
    rhs[0], rhs[1], rhs[2], rhs[3] = r0, r1, r2, r3


@nb.njit(cache=True)
def _residual_sum(t, tt, c, s, xk, a, b, coef, paired):
    """Σ (x − coef·design)² sample by sample, the design at the last a, b (sines at
    ``tt``: the positive half of ``t`` when ``paired``)."""
    k0, k1, k2, k3 = coef[0], coef[1], coef[2], coef[3]
    n, total = t.size, 0.0
    if not paired:
        for i in range(n):
            r = xk[i] - (k0 * c[i] + k1 * s[i] + k2 + k3 * t[i] * (b * c[i] - a * s[i]))
            total += r * r
        return total
    h = tt.size
    if n > 2 * h:  # the sample at t = 0: cos 1, sin 0, d 0
        total = (xk[h] - (k0 + k2)) ** 2
    for q in range(h):
        ci, si, tq = c[q], s[q], tt[q]
        rp = xk[n - h + q] - (k0 * ci + k1 * si + k2 + k3 * tq * (b * ci - a * si))
        rn = xk[h - 1 - q] - (k0 * ci - k1 * si + k2 - k3 * tq * (b * ci + a * si))
        total += rp * rp + rn * rn
    return total
