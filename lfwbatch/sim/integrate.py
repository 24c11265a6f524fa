"""The compiled runner: digital controller at the sheet's rate, plant integrated between samples.

Numerics. The outer loop is digital with a zero-order hold (the sheet: controller at
8192 Hz), so the servo drive is constant over each controller interval h = 122 us and the
plant is integrated over it. Linearised along a weld (contact, ramp up, hold), the stiffness
sits in the pilot valve: its Pade delay has poles at -30e3 +- 17e3j 1/s (|s| = sqrt(12)/D,
D = 0.1 ms; |h*lambda| = 4.2, beyond classical RK4's stability boundary of 2.8). Every
other eigenvalue has |h*lambda| <= 1.5 (the 3rd/4th-stage spools ring on their end-chamber
oil springs near 1.95 kHz), inside RK4's region. The pilot block (Pade delay and 2nd-order
spool, eqs 6-7, 4 states per valve) is linear with one input, the drive of the analog
3rd/4th-stage loops: dz/dt = A z + b*drive(x). So the runner integrates
dx/dt = L x + N(x), L the pilot blocks and N = f - L x the rest of the unreduced right-hand
side f, with the exponential Runge-Kutta method ETDRK4 (Cox & Matthews, J. Comput. Phys.
176, 430, 2002): the pilot states are propagated exactly by e^{hA} and the phi-functions of
hA (one augmented matrix exponential per pilot parameter set, :func:`pilot_propagators`),
the other states by classical RK4, to which ETDRK4 reduces where L = 0. N's pilot rows are
rank one (b times the drive), so a stage costs one right-hand side and a few 4x4 products.
An implicit method would need a 36x36 Jacobian solve per step instead.

Accuracy against solve_ivp Radau at rtol 1e-8 on the unreduced equations, 0.55 s of contact
and ramp up (tests/sim/test_reference.py), worst channel's RMS error as a share of its
standard deviation: 2.9e-4 with one step per controller sample (the default, ``substeps``
= 1 in :mod:`lfwbatch.sim.run`), 1.8e-5 with two; the target is 5e-3, so one step keeps a
17x margin. Measured alternatives: classical RK4 is unstable at one step (the Pade poles)
and needs two (2.3e-5, twice the cost); Lawson RK4 (pilot by an integrating factor) reaches
only 5.6e-3 at one step and ETDRK3 2.7e-3 (three right-hand sides, a 2x margin only).

Speed (benchmarks/sim_speed.py, docs/performance.md): 171-180x real time on one core for
a 6 s weld (0.68 us per controller sample), about 1800x the fastest solve_ivp set-up. The
loop has no Python in it and runs without numba's reference counting (:data:`NO_NRT`; the
caller allocates every array); the composition's and the controller's functions are
compiled again for it (:func:`loop_compiled`) with numpy's error model
(:data:`LOOP_OPTIONS`); the rates ``measure`` computes at an output sample are the first
stage of the next step. Parameters stay run-time array entries, so calibration
never recompiles; the pilot propagators are cached per pilot parameter set.

Blow-up (NaN, inf, pressures below absolute zero or above three times supply) stops the
run and is reported with its time; so does a piston beyond its end cushion (half the
working stroke plus the sheet's ``actuator.buffer_length``: the cylinder's end, which the
model does not represent). The batch goes on with the next weld.
"""

from __future__ import annotations

import dis
import hashlib
import types
from functools import cache, lru_cache

import numba as nb
import numpy as np
from scipy.linalg import expm

from lfwbatch.sim import params as P
from lfwbatch.sim.controller import HISTORY, X_MAX, control, controller_initial, track
from lfwbatch.sim.model import VALVE_A, VALVE_B, Composition
from lfwbatch.sim.valve import PADE2, PILOT_PARAMS, pilot_matrix

STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_PRESSURE_LOW = 2
STATUS_PRESSURE_HIGH = 3
STATUS_END_OF_STROKE = 4
STATUS_TEXT = {
    STATUS_OK: "ok",
    STATUS_NONFINITE: "state became NaN or infinite",
    STATUS_PRESSURE_LOW: "a pressure fell below absolute zero",
    STATUS_PRESSURE_HIGH: "a pressure rose above three times the supply pressure",
    STATUS_END_OF_STROKE: "the piston ran through its end cushion (actuator.buffer_length)",
}

#: Compile options of everything in the loop: numpy's error model (a division by zero gives
#: inf, caught as a blow-up, instead of raising ZeroDivisionError; the raise paths also kept
#: numba's reference counting alive and doubled the cost of the right-hand side) and only
#: the fast-math flag that cannot change a value ('nsz'). Reassociation, FMA contraction and
#: approximate reciprocals/functions ran 8 % faster but made the rounding depend on how numba
#: compiled a function (a process compiling cold and one loading the disk cache gave results
#: differing in the last bits), which broke "same result for any --jobs".
FASTMATH = {"nsz"}
LOOP_OPTIONS = {"fastmath": FASTMATH, "error_model": "numpy"}
#: The loop's functions create no arrays (the caller allocates), so they run without numba's
#: reference-counting runtime, whose atomic increments otherwise took a quarter of the loop.
NO_NRT = {"_nrt": False}
_SUFFIX = "__loop_" + hashlib.sha256(f"{sorted(FASTMATH)}|numpy|nonrt".encode()).hexdigest()[:8]
N_PILOT = 4
G, R1, R2, R3 = range(4)  # rows of the propagators' input vectors


def valve_offsets(comp: Composition) -> np.ndarray:
    """Offsets of the composition's servo-valve slices in its state vector: the thesis layout
    (valve A, valve B) unless the composition carries a ``valve_offsets`` attribute."""
    return np.asarray(getattr(comp, "valve_offsets", (VALVE_A, VALVE_B)), dtype=np.int64)


def _phi_columns(a: np.ndarray, b: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """(e^{tA}, rows t^k*phi_k(tA) b for k = 1..3) from one augmented exponential (Sidje 1998:
    exp(t [[A, b, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [0, 0, 0, 0]]))."""
    n = a.shape[0]
    m = np.zeros((n + 3, n + 3))
    m[:n, :n] = a
    m[:n, n] = b
    m[n, n + 1] = 1.0
    m[n + 1, n + 2] = 1.0
    e = expm(t * m)
    return e[:n, :n], e[:n, n:].T.copy()


@lru_cache(maxsize=256)
def _propagators(key: tuple[float, ...], h: float) -> tuple[np.ndarray, np.ndarray]:
    p = np.zeros(P.N_PARAMS)
    p[[P.VALVE_A_PARAMS + i for i in PILOT_PARAMS]] = key
    a, b = pilot_matrix(p, P.VALVE_A_PARAMS)
    b = b / b[PADE2]
    e, c = _phi_columns(a, b, h)
    e2, c2 = _phi_columns(a, b, 0.5 * h)
    # ETDRK4 weights: h*f1 = h(phi1 - 3phi2 + 4phi3), 2h*f2 = 2h(phi2 - 2phi3),
    # h*f3 = h(-phi2 + 4phi3), all of hA times b; g = (h/2) phi1(hA/2) b
    r1 = c[0] - 3.0 * c[1] / h + 4.0 * c[2] / h**2
    r2 = 2.0 * (c[1] / h - 2.0 * c[2] / h**2)
    r3 = -c[1] / h + 4.0 * c[2] / h**2
    return np.stack([e2, e, a]), np.stack([c2[0], r1, r2, r3])


def pilot_key(p: np.ndarray, q: int) -> tuple[float, ...]:
    """The pilot parameters of the valve whose block starts at ``q``."""
    return tuple(float(p[q + i]) for i in PILOT_PARAMS)


def pilot_propagators(
    p: np.ndarray, h: float, q: int = P.VALVE_A_PARAMS
) -> tuple[np.ndarray, np.ndarray]:
    """The pilot block's ETDRK4 operators for the valve with parameter block ``q`` and step
    ``h`` [s]: ``mats`` = (e^{hA/2}, e^{hA}, A) and ``vecs`` = (g, r1, r2, r3), the input
    vectors the stage drives multiply. Cached by the pilot's parameters."""
    return _propagators(pilot_key(p, q), float(h))


def valve_propagators(comp: Composition, p: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`pilot_propagators` of each of ``comp``'s valves, stacked (valve first)."""
    pairs = [pilot_propagators(p, h, q) for q in comp.valve_params]
    return np.stack([m for m, _ in pairs]), np.stack([v for _, v in pairs])


def check_composition(
    comp: Composition, p: np.ndarray, ep: np.ndarray, x0: np.ndarray, aux: np.ndarray
) -> bool:
    """Check what the runner assumes of ``comp`` at its initial state ``x0`` (``aux``: one row
    of its per-sample inputs): its rates at the valve offsets are the pilot block A z + b*drive
    of :func:`lfwbatch.sim.valve.pilot_matrix` with each valve's parameters (ValueError if
    not). Returns whether its ``measure`` leaves dx/dt in its ``dx`` argument, which the
    runner then reuses."""
    args = (0.5, 0.0, 0.0, p[P.SUPPLY_PA], p, ep, aux)
    f0 = np.empty_like(x0)
    fj = np.empty_like(x0)
    comp.rhs(x0, *args, f0)
    offsets = valve_offsets(comp)
    if len(offsets) != len(comp.valve_params):
        raise ValueError(
            f"composition {comp.name!r}: {len(offsets)} valve offsets but "
            f"{len(comp.valve_params)} valve parameter blocks"
        )
    for o, q in zip(offsets, comp.valve_params, strict=True):
        a, b = pilot_matrix(p, q)
        b = b / b[PADE2]
        z = x0[o : o + N_PILOT]
        lin = a @ z
        drive = f0[o + PADE2] - lin[PADE2]
        ok = np.allclose(f0[o : o + N_PILOT], lin + b * drive, rtol=1e-9, atol=1e-12)
        for j in range(N_PILOT):
            x = x0.copy()
            x[o + j] += 1e-3
            comp.rhs(x, *args, fj)
            col = (fj[o : o + N_PILOT] - f0[o : o + N_PILOT]) / 1e-3
            ok &= bool(np.all(np.abs(col - a[:, j]) <= 1e-6 * np.abs(a).max(axis=1)))
        if not ok:
            raise ValueError(
                f"composition {comp.name!r}: the states at valve offset {o} do not follow "
                "lfwbatch.sim.valve.pilot; give the composition a valve_offsets attribute"
            )
    fj[:] = np.nan
    comp.measure(x0, *args, fj, np.empty(len(comp.outputs)))
    return bool(np.array_equal(fj, f0))


_LOOP_COPIES: dict = {}
_IN_PROGRESS: set = set()


def _loaded_globals(code: types.CodeType) -> set[str]:
    """Names ``code`` (and the code it nests) loads as globals: LOAD_GLOBAL only, so an
    attribute such as ``M.rhs`` is not taken for the module's own global ``rhs``."""
    names = {i.argval for i in dis.get_instructions(code) if i.opname == "LOAD_GLOBAL"}
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _loaded_globals(const)
    return names


def _attributes(code: types.CodeType) -> set[str]:
    """Attribute names ``code`` reads (``M.f`` reads ``f``)."""
    names = {i.argval for i in dis.get_instructions(code) if i.opname == "LOAD_ATTR"}
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _attributes(const)
    return names


def _is_compiled_call(g) -> bool:
    return hasattr(g, "py_func") and g.targetoptions.get("inline", "never") == "never"


def loop_compiled(f):
    """The numba function ``f`` compiled again with :data:`LOOP_OPTIONS` and :data:`NO_NRT`,
    and so every non-inlined numba function it calls (inlined ones take the caller's options),
    by name or as a module attribute (``M.rhs``: the module is replaced by a copy whose
    numba functions are the loop copies); anything else is returned unchanged. The copy is
    cached on disk beside the original under a name carrying the options (numba's cache key
    does not include them). A function that calls itself is refused (ValueError)."""
    py = getattr(f, "py_func", None)
    if py is None:
        return f
    if f in _LOOP_COPIES:
        return _LOOP_COPIES[f]
    if f in _IN_PROGRESS:
        raise ValueError(
            f"{py.__module__}.{py.__qualname__} calls itself; the loop's functions cannot recurse"
        )
    _IN_PROGRESS.add(f)
    try:
        globs = dict(py.__globals__)
        attrs = _attributes(py.__code__)
        for name in _loaded_globals(py.__code__):
            g = globs.get(name)
            if _is_compiled_call(g):
                globs[name] = loop_compiled(g)
            elif isinstance(g, types.ModuleType) and any(
                _is_compiled_call(getattr(g, a, None)) for a in attrs
            ):
                proxy = types.ModuleType(g.__name__)
                proxy.__dict__.update(vars(g))
                for a in attrs:
                    if _is_compiled_call(getattr(g, a, None)):
                        setattr(proxy, a, loop_compiled(getattr(g, a)))
                globs[name] = proxy
        copy = types.FunctionType(py.__code__, globs, py.__name__, py.__defaults__, py.__closure__)
        copy.__qualname__ = py.__qualname__ + _SUFFIX
        copy.__module__ = py.__module__
        copy.__doc__ = py.__doc__
        options = {k: v for k, v in f.targetoptions.items() if k in ("inline", "boundscheck")}
        cached = type(getattr(f, "_cache", None)).__name__ not in ("NullCache", "NoneType")
        _LOOP_COPIES[f] = nb.njit(cache=cached, **options, **LOOP_OPTIONS, **NO_NRT)(copy)
    finally:
        _IN_PROGRESS.discard(f)
    return _LOOP_COPIES[f]


@nb.njit(inline="always", **LOOP_OPTIONS, **NO_NRT)
def _drive(k: np.ndarray, z: np.ndarray, o: int, ops: np.ndarray, v: int) -> float:
    """Valve ``v``'s pilot input at a stage: its Pade state's rate minus that row of A z."""
    acc = k[o + PADE2]
    for i in range(N_PILOT):
        acc -= ops[v, 2, PADE2, i] * z[o + i]
    return acc


@nb.njit(inline="always", **LOOP_OPTIONS, **NO_NRT)
def _affine(
    ops: np.ndarray,
    v: int,
    which: int,
    z: np.ndarray,
    vecs: np.ndarray,
    row: int,
    s: float,
    out: np.ndarray,
    o: int,
):
    """out[o:o+4] = m @ z[o:o+4] + vecs[v, row]*s, m = valve v's operator ops[v, which]."""
    for r in range(N_PILOT):
        acc = vecs[v, row, r] * s
        for i in range(N_PILOT):
            acc += ops[v, which, r, i] * z[o + i]
        out[o + r] = acc


# The loop's source, bound to a composition by :func:`_bind`: ``rhs``, ``feedback``,
# ``measure``, ``control_``, ``track_``, ``pressure_states``, ``vo``, ``nv``, ``ys`` and
# ``_step`` are globals of each bound copy, not closure cells, so numba can cache the copy on
# disk. The module-level values below are placeholders that every bound copy replaces.
rhs = feedback = measure = control_ = track_ = None
pressure_states = vo = np.zeros(0, dtype=np.int64)
nv = ys = 0
E2, E1 = 0, 1  # which operator of ops[v]: e^{hA/2}, e^{hA} (2 is A itself)


def _step(x, u, fz, x_max, ps, p, ep, aux, h, ops, vecs, k1, k2, k3, k4, tmp, sa, sb, d, have_k1):
    """One ETDRK4 step of length h [s]. Work arrays: the stages' rates k1..k4 (k1 already
    holds dx/dt at x when ``have_k1``), the stage state tmp, pilot states sa (stage a)
    and sb, drives d[valve, stage]; ``ops``/``vecs`` are each valve's pilot operators."""
    n = x.shape[0]
    if not have_k1:
        rhs(x, u, fz, x_max, ps, p, ep, aux, k1)
    for i in range(n):
        tmp[i] = x[i] + 0.5 * h * k1[i]
    for v in range(nv):
        o = vo[v]
        d[v, 0] = _drive(k1, x, o, ops, v)
        _affine(ops, v, E2, x, vecs, G, 0.0, sb, o)  # e^{hA/2} z
        for r in range(N_PILOT):
            sa[o + r] = sb[o + r] + vecs[v, G, r] * d[v, 0]  # a = e^{hA/2} z + g*d1
            tmp[o + r] = sa[o + r]
    rhs(tmp, u, fz, x_max, ps, p, ep, aux, k2)
    for v in range(nv):
        d[v, 1] = _drive(k2, tmp, vo[v], ops, v)
    for i in range(n):
        tmp[i] = x[i] + 0.5 * h * k2[i]
    for v in range(nv):
        o = vo[v]
        for r in range(N_PILOT):
            tmp[o + r] = sb[o + r] + vecs[v, G, r] * d[v, 1]  # b = e^{hA/2} z + g*d2
    rhs(tmp, u, fz, x_max, ps, p, ep, aux, k3)
    for v in range(nv):
        d[v, 2] = _drive(k3, tmp, vo[v], ops, v)
    for i in range(n):
        tmp[i] = x[i] + h * k3[i]
    for v in range(nv):  # c = e^{hA/2} a + g*(2 d3 - d1)
        _affine(ops, v, E2, sa, vecs, G, 2.0 * d[v, 2] - d[v, 0], tmp, vo[v])
    rhs(tmp, u, fz, x_max, ps, p, ep, aux, k4)
    for v in range(nv):
        o = vo[v]
        d[v, 3] = _drive(k4, tmp, o, ops, v)
        _affine(ops, v, E1, x, vecs, R1, d[v, 0], sb, o)
        for r in range(N_PILOT):
            sb[o + r] += vecs[v, R2, r] * (d[v, 1] + d[v, 2]) + vecs[v, R3, r] * d[v, 3]
    for i in range(n):
        x[i] += h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
    for v in range(nv):
        o = vo[v]
        for r in range(N_PILOT):
            x[o + r] = sb[o + r]


def _run_core(
    p,
    ep,
    x,
    cmd,
    fz,
    mode,
    ps,
    aux,
    out_k,
    out_w,
    substeps,
    ops,
    vecs,
    work,
    cs,
    hist,
    out,
    reuse,
):
    """The sample loop; every array is allocated by the caller (``x`` is advanced in place,
    ``out`` filled, one column per output channel), so it runs without numba's reference
    counting. With ``reuse``, the rates ``measure`` computes at a sample are the first stage
    of the step that follows."""
    n = cmd.shape[0]
    n_states = x.shape[0]
    n_out = out.shape[1]
    k1, k2, k3, k4, tmp, sa, sb, scratch = (
        work[0],
        work[1],
        work[2],
        work[3],
        work[4],
        work[5],
        work[6],
        work[7],
    )
    row = work[8, :n_out]
    d = work[9, : 4 * nv].reshape((nv, 4))
    cmd_hist, pos_hist = hist[0], hist[1]
    fs = p[P.CTRL_RATE_HZ]
    h = 1.0 / fs / substeps
    next_out = 0
    p_low = -p[P.ATM_PA]
    p_high = 3.0 * p[P.SUPPLY_PA]
    y_end = p[P.ACT_END_M]
    if reuse:
        scratch = k1
    for j in range(n):
        auxj = aux[j]
        have_k1 = False
        pos, force = feedback(x, fz[j], cs[X_MAX], p, ep, auxj)
        u = control_(j, cs, cmd_hist, pos_hist, cmd[j], mode[j], pos, force, p)
        while next_out < out_k.shape[0] and out_k[next_out] <= j:
            measure(x, u, fz[j], cs[X_MAX], ps[j], p, ep, auxj, scratch, row)
            have_k1 = reuse
            if out_k[next_out] == j:
                for c in range(n_out):
                    out[next_out, c] = row[c] * (1.0 - out_w[next_out])
                if out_w[next_out] == 0.0:
                    next_out += 1
                else:
                    break
            else:  # second end of a blended output
                for c in range(n_out):
                    out[next_out, c] += row[c] * out_w[next_out]
                next_out += 1
        if j == n - 1:
            break
        for _ in range(substeps):
            _step(x, u, fz[j], cs[X_MAX], ps[j], p, ep, auxj, h, ops, vecs,
                  k1, k2, k3, k4, tmp, sa, sb, d, have_k1)  # fmt: skip
            have_k1 = False
        track_(cs, feedback(x, fz[j], cs[X_MAX], p, ep, auxj)[0], p)
        total = 0.0  # NaN or inf in any state makes the sum non-finite
        for i in range(n_states):
            total += x[i]
        if not np.isfinite(total):
            return STATUS_NONFINITE, (j + 1) / fs
        for i in pressure_states:
            if x[i] < p_low:
                return STATUS_PRESSURE_LOW, (j + 1) / fs
            if x[i] > p_high:
                return STATUS_PRESSURE_HIGH, (j + 1) / fs
        if abs(x[ys]) > y_end:
            return STATUS_END_OF_STROKE, (j + 1) / fs
    return STATUS_OK, np.nan


def _bind(comp: Composition):
    """The sample loop compiled for ``comp``: the template functions above copied with the
    composition's functions as globals, under names carrying the composition, and cached on
    disk like any numba function (a fresh process then loads instead of compiling)."""
    tag = "__" + "".join(c if c.isalnum() else "_" for c in comp.name) + _SUFFIX
    globs = dict(globals())
    vo = valve_offsets(comp)
    globs.update(
        rhs=loop_compiled(comp.rhs), feedback=loop_compiled(comp.feedback),
        measure=loop_compiled(comp.measure), control_=loop_compiled(control),
        track_=loop_compiled(track), pressure_states=comp.pressure_states, vo=vo, nv=len(vo),
        ys=comp.stroke_state,
    )  # fmt: skip
    step = rebound(_step, globs, tag)
    globs["_step"] = nb.njit(inline="always", cache=True, **LOOP_OPTIONS, **NO_NRT)(step)
    return nb.njit(cache=True, **LOOP_OPTIONS, **NO_NRT)(rebound(_run_core, globs, tag))


def rebound(f, globs: dict, tag: str):
    """The Python function ``f`` with the globals ``globs`` and a qualified name ending in
    ``tag`` (numba caches a compiled copy on disk under that name)."""
    copy = types.FunctionType(f.__code__, globs, f.__name__, f.__defaults__, f.__closure__)
    copy.__qualname__ = f.__qualname__ + tag
    copy.__module__ = f.__module__
    copy.__doc__ = f.__doc__
    return copy


@cache
def runner(comp: Composition):
    """Compile (once per composition) and return the run function for ``comp``.

    ``run(p, ep, x0, cmd, fz, mode, ps, aux, out_k, out_w, substeps)`` simulates
    ``len(cmd)`` controller samples with ``substeps`` ETDRK4 steps each; inputs are per
    controller sample (position command [m], forge force [N], control mode 0/1, supply
    pressure [Pa], and ``aux``, a 2-D array of per-sample disturbance inputs whose columns
    the composition defines — none for the thesis model; the synthetic plant's sensor and
    wiring faults); output row i blends samples out_k[i] and out_k[i]+1 with weight out_w[i].
    Returns (outputs, status, fail_time_s).

    What the runner assumes of a composition, checked on its first run
    (:func:`check_composition`): its servo valves sit at :func:`valve_offsets` and their
    pilots follow :func:`lfwbatch.sim.valve.pilot`; its ``rhs``, ``feedback`` and ``measure``
    create no arrays (they run compiled without reference counting).
    """
    run_core = _bind(comp)
    n_valves = len(valve_offsets(comp))
    n_out = len(comp.outputs)
    checked: dict[tuple[float, ...], bool] = {}

    def run(p, ep, x0, cmd, fz, mode, ps, aux, out_k, out_w, substeps):
        key = sum((pilot_key(p, q) for q in comp.valve_params), ())
        if key not in checked:
            row = aux[0] if len(aux) else np.zeros(aux.shape[1])
            checked[key] = check_composition(comp, p, ep, x0, row)
        ops, vecs = valve_propagators(comp, p, 1.0 / p[P.CTRL_RATE_HZ] / substeps)
        n_states = len(x0)
        work = np.zeros((10, max(n_states, n_out, 4 * n_valves)))
        out = np.full((len(out_k), n_out), np.nan)
        status, fail_t = run_core(
            p, ep, x0.copy(), cmd, fz, mode, ps, aux, out_k, out_w, substeps, ops, vecs, work,
            controller_initial(p), np.zeros((2, HISTORY)), out, checked[key],
        )  # fmt: skip
        return out, status, fail_t

    return run
