"""A model's composition from its physics terms: the thesis equations with the terms' hooks.

The thesis model's ``rhs``, ``measure`` and ``feedback`` (:mod:`lfwbatch.sim.model`) call
hook functions that are no-ops for the thesis model. :func:`compose` copies them with the hooks bound to
the active terms' functions (each copy with its ``S0``/``Q0``/``O0`` set to where the term's
states, vector entries and output columns sit, several terms at one hook chained in
registry order), so the equations are written once and a term is one module. The copies
carry the terms in their names, so numba caches each composition on disk like any other
function: a fresh process loads it instead of compiling. A model without terms is
:data:`lfwbatch.sim.model.THESIS_MODEL` itself.
"""

from __future__ import annotations

from functools import cache

import numba as nb
import numpy as np

from lfwbatch.sim import model as M
from lfwbatch.sim import params as P
from lfwbatch.sim.integrate import rebound
from lfwbatch.sim.terms import MODULES, TERMS
from lfwbatch.sim.terms.base import HOOKS

# Templates chaining two functions FIRST, SECOND at one hook point (bound by _chain).
FIRST = SECOND = None


def _chain_supply(x, ps, p):
    return SECOND(x, FIRST(x, ps, p), p)


def _chain_drive(x, v, u, p, dx):
    return SECOND(x, v, FIRST(x, v, u, p, dx), p, dx)


def _chain_flows(x, o, q, v, q1, q2, p1, p2, ps, p):
    q1, q2 = FIRST(x, o, q, v, q1, q2, p1, p2, ps, p)
    return SECOND(x, o, q, v, q1, q2, p1, p2, ps, p)


def _chain_spool(x, o, q, v, p1, p2, ps, p, dx):
    FIRST(x, o, q, v, p1, p2, ps, p, dx)
    return SECOND(x, o, q, v, p1, p2, ps, p, dx)


def _chain_rates(x, q1, q2, p, dx):
    FIRST(x, q1, q2, p, dx)
    return SECOND(x, q1, q2, p, dx)


def _chain_force(x, p):
    return FIRST(x, p) + SECOND(x, p)


def _chain_load(x, v, x_max, fz, p):
    return FIRST(x, v, x_max, fz, p) + SECOND(x, v, x_max, fz, p)


def _chain_mechanics(x, p, dx):
    FIRST(x, p, dx)
    return SECOND(x, p, dx)


def _chain_position(x, y, p):
    return SECOND(x, FIRST(x, y, p), p)


def _chain_outputs(x, u, ps, p, out):
    FIRST(x, u, ps, p, out)
    return SECOND(x, u, ps, p, out)


_CHAINS = {
    "supply": _chain_supply, "drive": _chain_drive, "flows": _chain_flows,
    "spool": _chain_spool, "rates": _chain_rates, "force": _chain_force, "load": _chain_load,
    "mechanics": _chain_mechanics, "position": _chain_position, "outputs": _chain_outputs,
}  # fmt: skip
#: Hooks that the controller's feedback reads too (it is then compiled per composition).
_FEEDBACK_HOOKS = ("load", "position")


def _has_code(term_id: str) -> bool:
    """Whether term ``term_id`` adds anything to the compiled model (hooks, states, outputs
    or vector entries)."""
    term, module = TERMS[term_id], MODULES[term_id]
    own = term.states or term.outputs or term.n_params
    return bool(own) or any(hasattr(module, h) for h in HOOKS)


def _inline(f, globs: dict, tag: str):
    """``f`` (a Python or numba function) bound to ``globs``, compiled inline-always."""
    py = getattr(f, "py_func", f)
    return nb.njit(cache=True, inline="always")(rebound(py, {**py.__globals__, **globs}, tag))


@cache
def compose(term_ids: tuple[str, ...]) -> M.Composition:
    """The composition of the thesis model with the terms ``term_ids`` (registry order;
    terms without code of their own, which only name sheet entries, add nothing)."""
    ids = tuple(i for i in TERMS if i in term_ids and _has_code(i))
    if not ids:
        return M.THESIS_MODEL
    tag = "__with_" + "_".join(i.replace("-", "_") for i in ids)
    s, q, o = M.N_STATES, P.N_PARAMS, len(M.OUTPUTS)
    hooks: dict[str, list] = {h: [] for h in HOOKS}
    outputs = list(M.OUTPUTS)
    initials = []
    for term_id in ids:
        term, module = TERMS[term_id], MODULES[term_id]
        for h in HOOKS:
            if hasattr(module, h):
                hooks[h].append(_inline(getattr(module, h), {"S0": s, "Q0": q, "O0": o}, tag))
        if hasattr(module, "initial"):
            initials.append((module.initial, s))
        s, q, o = s + len(term.states), q + term.n_params, o + len(term.outputs)
        outputs += term.outputs
    bound = {}
    for h, fns in hooks.items():
        if not fns:
            continue
        f = fns[0]
        for k, g in enumerate(fns[1:]):
            f = _inline(_CHAINS[h], {"FIRST": f, "SECOND": g}, f"{tag}_{k}")
        bound["term_" + h] = f
    globs = {**vars(M), **bound}
    rhs = nb.njit(cache=True)(rebound(M.rhs.py_func, globs, tag))
    measure = nb.njit(cache=True)(rebound(M.measure.py_func, {**globs, "rhs": rhs}, tag))
    feedback = M.feedback
    if any(hooks[h] for h in _FEEDBACK_HOOKS):
        feedback = nb.njit(cache=True)(rebound(M.feedback.py_func, globs, tag))
    n_states = s

    def initial_state(p: np.ndarray, ep: np.ndarray) -> np.ndarray:
        """The thesis model's initial state; the terms' states from their ``initial``, else
        zero."""
        x = np.zeros(n_states)
        x[: M.N_STATES] = M.initial_state(p, ep)
        for initial, s0 in initials:
            initial(x, s0, p)
        return x

    return M.Composition(
        name="thesis-ch4+" + "+".join(ids),
        n_states=n_states,
        rhs=rhs,
        feedback=feedback,
        measure=measure,
        initial_state=initial_state,
        pressure_states=M.PRESSURE_STATES,
        outputs=tuple(outputs),
    )
