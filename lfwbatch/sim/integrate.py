"""The compiled runner: digital controller at the sheet's rate, plant integrated between samples.

(docstring finalised below after measurements)
"""

from __future__ import annotations

from functools import cache, lru_cache

import numba as nb
import numpy as np
from scipy.linalg import expm

from lfwbatch.sim import params as P
from lfwbatch.sim.controller import HISTORY, X_MAX, control, controller_initial, track
from lfwbatch.sim.model import N_OUTPUTS, VALVE_A, VALVE_B, Composition
from lfwbatch.sim.valve import PADE2, PILOT_PARAMS, pilot_matrix

STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_PRESSURE_LOW = 2
STATUS_PRESSURE_HIGH = 3
STATUS_PILOT_LAYOUT = 4
STATUS_TEXT = {
    STATUS_OK: "ok",
    STATUS_NONFINITE: "state became NaN or infinite",
    STATUS_PRESSURE_LOW: "a pressure fell below absolute zero",
    STATUS_PRESSURE_HIGH: "a pressure rose above three times the supply pressure",
    STATUS_PILOT_LAYOUT: (
        "the composition's pilot states do not follow lfwbatch.sim.valve.pilot at its "
        "valve offsets (set the composition's valve_offsets)"
    ),
}

#: Fast-math flags of the compiled loop: no 'nnan'/'ninf', so NaN and inf stay detectable.
FASTMATH = frozenset({"contract", "arcp", "nsz", "afn", "reassoc"})
N_PILOT = 4
SCHEME = "etdrk4"


def valve_offsets(comp: Composition) -> np.ndarray:
    """Offsets of the composition's servo-valve slices in its state vector (the thesis layout,
    valve A then valve B, unless the composition carries ``valve_offsets``)."""
    return np.asarray(getattr(comp, "valve_offsets", (VALVE_A, VALVE_B)), dtype=np.int64)


def _phi_vectors(a: np.ndarray, b: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """(e^{tA}, [t*phi1(tA) b, t^2*phi2(tA) b, t^3*phi3(tA) b]) from one augmented exponential."""
    n = a.shape[0]
    m = np.zeros((n + 3, n + 3))
    m[:n, :n] = a
    m[:n, n] = b
    m[n, n + 1] = 1.0
    m[n + 1, n + 2] = 1.0
    e = expm(t * m)
    return e[:n, :n], e[:n, n:].T.copy()


@lru_cache(maxsize=256)
def _propagators(key: tuple[float, ...], h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact-update matrices and input vectors of the pilot block for step ``h`` [s]."""
    p = np.zeros(P.N_PARAMS)
    p[list(PILOT_PARAMS)] = key
    a, b = pilot_matrix(p)
    b = b / b[PADE2]
    e, c = _phi_vectors(a, b, h)
    e2, c2 = _phi_vectors(a, b, 0.5 * h)
    mats = np.stack([e2, e, a])
    if SCHEME == "etdrk4":
        # Cox & Matthews (2002): f1 = phi1-3phi2+4phi3, f2 = phi2-2phi3, f3 = -phi2+4phi3
        g = c2[0]
        r1 = c[0] - 3.0 * c[1] / h + 4.0 * c[2] / h**2
        r2 = 2.0 * (c[1] / h - 2.0 * c[2] / h**2)
        r3 = -c[1] / h + 4.0 * c[2] / h**2
        vecs = np.stack([g, r1, r2, r3])
    else:  # Lawson (integrating factor) RK4
        vecs = np.stack([b, e2 @ b, e @ b, b])
    return mats, vecs, b


def pilot_propagators(p: np.ndarray, h: float):
    """The pilot block's exact-update matrices for parameter vector ``p`` and step ``h`` [s]
    (cached by the pilot parameters)."""
    return _propagators(tuple(float(p[i]) for i in PILOT_PARAMS), float(h))


def _fast(f):
    """``f`` recompiled with :data:`FASTMATH` (a numba dispatcher), else ``f`` itself."""
    py = getattr(f, "py_func", None)
    return f if py is None else nb.njit(fastmath=set(FASTMATH))(py)


@cache
def runner(comp: Composition):
    """Compile (once per composition) and return the run function for ``comp``.

    ``run(p, ep, x0, cmd, fz, mode, ps, aux, out_k, out_w, substeps)`` simulates
    ``len(cmd)`` controller samples; inputs are per controller sample (position command [m],
    forge force [N], control mode 0/1, supply pressure [Pa], and ``aux``, a 2-D array of
    per-sample disturbance inputs whose columns the composition defines — none for the
    thesis model; the synthetic plant's sensor and wiring faults); output row i blends samples
    out_k[i] and out_k[i]+1 with weight out_w[i]. Returns (outputs, status, fail_time_s).
    """
    rhs = _fast(comp.rhs)
    feedback = _fast(comp.feedback)
    measure = _fast(comp.measure)
    pressure_states = comp.pressure_states
    vo = valve_offsets(comp)
    nv = vo.shape[0]
    etd = SCHEME == "etdrk4"

    @nb.njit(fastmath=set(FASTMATH))
    def pilot_ok(x0, fz, ps, p, ep, aux, mats, b, dx, f0, tmp):
        """Probe: the pilot rows are A z + b*drive at the valve offsets."""
        a = mats[2]
        rhs(x0, 0.5, fz, 0.0, ps, p, ep, aux, f0)
        for v in range(nv):
            o = vo[v]
            drive = f0[o + PADE2]
            for i in range(N_PILOT):
                drive -= a[PADE2, i] * x0[o + i]
            for r in range(N_PILOT):
                lin = 0.0
                for i in range(N_PILOT):
                    lin += a[r, i] * x0[o + i]
                if abs(f0[o + r] - lin - b[r] * drive) > 1e-9 * (abs(lin) + abs(b[r] * drive)) + 1e-12:
                    return False
            for j in range(N_PILOT):
                for i in range(x0.shape[0]):
                    tmp[i] = x0[i]
                tmp[o + j] += 1e-3
                rhs(tmp, 0.5, fz, 0.0, ps, p, ep, aux, dx)
                for r in range(N_PILOT):
                    col = (dx[o + r] - f0[o + r]) / 1e-3
                    scale = 0.0
                    for i in range(N_PILOT):
                        scale = max(scale, abs(a[r, i]))
                    if abs(col - a[r, j]) > 1e-6 * scale:
                        return False
        return True

    @nb.njit(fastmath=set(FASTMATH), inline="always")
    def drives(k, z, a, d, s):
        """Pilot input of each valve at this stage: its Pade-state rate minus A z."""
        for v in range(nv):
            o = vo[v]
            acc = k[o + PADE2]
            for i in range(N_PILOT):
                acc -= a[PADE2, i] * z[o + i]
            d[v, s] = acc

    @nb.njit(fastmath=set(FASTMATH), inline="always")
    def matvec(m, x, o, out, v, extra_vec, extra_scale):
        for r in range(N_PILOT):
            acc = extra_vec[r] * extra_scale
            for i in range(N_PILOT):
                acc += m[r, i] * x[o + i]
            out[v, r] = acc

    @nb.njit(fastmath=set(FASTMATH))
    def step(x, u, fz, x_max, ps, p, ep, aux, h, mats, vecs, k1, k2, k3, k4, tmp, d, za, zb):
        n = x.shape[0]
        e2, e, a = mats[0], mats[1], mats[2]
        rhs(x, u, fz, x_max, ps, p, ep, aux, k1)
        drives(k1, x, a, d, 0)
        for i in range(n):
            tmp[i] = x[i] + 0.5 * h * k1[i]
        for v in range(nv):
            o = vo[v]
            if etd:
                matvec(e2, x, o, za, v, vecs[0], d[v, 0])  # a = E2 z + g d1
                matvec(e2, x, o, zb, v, vecs[0], 0.0)  # E2 z
            else:
                for r in range(N_PILOT):
                    zb[v, r] = x[o + r] + 0.5 * h * vecs[0][r] * d[v, 0]
                for r in range(N_PILOT):
                    acc = 0.0
                    for i in range(N_PILOT):
                        acc += e2[r, i] * zb[v, i]
                    za[v, r] = acc
                matvec(e2, x, o, zb, v, vecs[0], 0.0)
            for r in range(N_PILOT):
                tmp[o + r] = za[v, r]
        rhs(tmp, u, fz, x_max, ps, p, ep, aux, k2)
        drives(k2, tmp, a, d, 1)
        for i in range(n):
            tmp[i] = x[i] + 0.5 * h * k2[i]
        for v in range(nv):
            o = vo[v]
            for r in range(N_PILOT):
                gg = vecs[0][r] if etd else 0.5 * h * vecs[0][r]
                tmp[o + r] = zb[v, r] + gg * d[v, 1]
        rhs(tmp, u, fz, x_max, ps, p, ep, aux, k3)
        drives(k3, tmp, a, d, 2)
        for i in range(n):
            tmp[i] = x[i] + h * k3[i]
        for v in range(nv):
            o = vo[v]
            for r in range(N_PILOT):
                if etd:
                    acc = vecs[0][r] * (2.0 * d[v, 2] - d[v, 0])
                    for i in range(N_PILOT):
                        acc += e2[r, i] * za[v, i]
                else:
                    acc = h * vecs[1][r] * d[v, 2]
                    for i in range(N_PILOT):
                        acc += e[r, i] * x[o + i]
                tmp[o + r] = acc
        rhs(tmp, u, fz, x_max, ps, p, ep, aux, k4)
        drives(k4, tmp, a, d, 3)
        for v in range(nv):
            o = vo[v]
            for r in range(N_PILOT):
                if etd:
                    acc = vecs[1][r] * d[v, 0] + vecs[2][r] * (d[v, 1] + d[v, 2]) + vecs[3][r] * d[v, 3]
                else:
                    acc = h / 6.0 * (vecs[2][r] * d[v, 0] + 2.0 * vecs[1][r] * (d[v, 1] + d[v, 2]) + vecs[0][r] * d[v, 3])
                for i in range(N_PILOT):
                    acc += e[r, i] * x[o + i]
                za[v, r] = acc
        for i in range(n):
            x[i] += h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
        for v in range(nv):
            o = vo[v]
            for r in range(N_PILOT):
                x[o + r] = za[v, r]

    @nb.njit(fastmath=set(FASTMATH))
    def run_core(p, ep, x0, cmd, fz, mode, ps, aux, out_k, out_w, substeps, mats, vecs, b):
        n = cmd.shape[0]
        n_states = x0.shape[0]
        x = x0.copy()
        k1 = np.empty(n_states)
        k2 = np.empty(n_states)
        k3 = np.empty(n_states)
        k4 = np.empty(n_states)
        tmp = np.empty(n_states)
        d = np.empty((nv, 4))
        za = np.empty((nv, N_PILOT))
        zb = np.empty((nv, N_PILOT))
        scratch = np.empty(n_states)
        row = np.empty(N_OUTPUTS)
        out = np.full((out_k.shape[0], N_OUTPUTS), np.nan)
        if not pilot_ok(x0, fz[0], ps[0], p, ep, aux[0], mats, b, k1, k2, tmp):
            return out, STATUS_PILOT_LAYOUT, 0.0
        fs = p[P.CTRL_RATE_HZ]
        h = 1.0 / fs / substeps
        cs = controller_initial(p)
        cmd_hist = np.zeros(HISTORY)
        pos_hist = np.zeros(HISTORY)
        next_out = 0
        p_low = -p[P.ATM_PA]
        p_high = 3.0 * p[P.SUPPLY_PA]
        for k in range(n):
            pos, force = feedback(x, fz[k], cs[X_MAX], p, ep, aux[k])
            u = control(k, cs, cmd_hist, pos_hist, cmd[k], mode[k], pos, force, p)
            while next_out < out_k.shape[0] and out_k[next_out] <= k:
                measure(x, u, fz[k], cs[X_MAX], ps[k], p, ep, aux[k], scratch, row)
                if out_k[next_out] == k:
                    for j in range(N_OUTPUTS):
                        out[next_out, j] = row[j] * (1.0 - out_w[next_out])
                    if out_w[next_out] == 0.0:
                        next_out += 1
                    else:
                        break
                else:  # second end of a blended output
                    for j in range(N_OUTPUTS):
                        out[next_out, j] += row[j] * out_w[next_out]
                    next_out += 1
            if k == n - 1:
                break
            for _ in range(substeps):
                step(x, u, fz[k], cs[X_MAX], ps[k], p, ep, aux[k], h, mats, vecs,
                     k1, k2, k3, k4, tmp, d, za, zb)  # fmt: skip
            track(cs, feedback(x, fz[k], cs[X_MAX], p, ep, aux[k])[0], p)
            total = 0.0
            for i in range(n_states):
                total += x[i]
            if not np.isfinite(total):
                return out, STATUS_NONFINITE, (k + 1) / fs
            for i in pressure_states:
                if x[i] < p_low:
                    return out, STATUS_PRESSURE_LOW, (k + 1) / fs
                if x[i] > p_high:
                    return out, STATUS_PRESSURE_HIGH, (k + 1) / fs
        return out, STATUS_OK, np.nan

    def run(p, ep, x0, cmd, fz, mode, ps, aux, out_k, out_w, substeps):
        mats, vecs, b = pilot_propagators(p, 1.0 / p[P.CTRL_RATE_HZ] / substeps)
        return run_core(p, ep, x0, cmd, fz, mode, ps, aux, out_k, out_w, substeps, mats, vecs, b)

    return run
