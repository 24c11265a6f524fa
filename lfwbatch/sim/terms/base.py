"""What a physics term is: its parameters, states, outputs and the hooks it fills.

A term is one module of :mod:`lfwbatch.sim.terms` holding a :class:`Term` named ``TERM``
and numba functions named after the hook points of the model's equations
(:mod:`lfwbatch.sim.model`: ``supply``, ``drive``, ``flows``, ``spool``, ``rates``,
``force``, ``load``, ``mechanics``, ``position``, ``outputs``; a term fills only those it
needs), and optionally a Python ``initial(x, s0, p)`` that sets its states (at ``s0``) in
the initial state (they start at zero otherwise). A term that only names sheet entries the
thesis equations already carry (``actuator.cross_port_bleed``) has no hooks and compiles
nothing. The functions read their own states, vector
entries and output columns at the module globals ``S0``, ``Q0`` and ``O0``, which
:func:`lfwbatch.sim.terms.compose.compose` binds to where the term sits in a model (the
placeholders below are never used as they are).

Signatures of the hook points (``v``: valve 0 = A, 1 = B; ``o``: its state offset; ``q``:
its parameter block; pressures [Pa], flows [m^3/s]):

- ``supply(x, ps, p) -> ps``: the supply pressure the valves see;
- ``drive(x, v, u, p, dx) -> u``: valve ``v``'s input from the servo drive ``u``;
- ``flows(x, o, q, v, q1, q2, p1, p2, ps, p) -> (q1, q2)``: valve ``v``'s 4th-stage flows;
- ``spool(x, o, q, v, p1, p2, ps, p, dx) -> 0.0``: extra spool forces, added to ``dx``;
- ``rates(x, q1, q2, p, dx) -> 0.0``: rates of the term's states from the actuator flows;
- ``force(x, p) -> f``: extra force on the actuator piston along +y [N], inside the load
  cell (it moves the mass, the load cell does not see it: seal friction);
- ``load(x, v, x_max, fz, p) -> f``: extra external load on the cage [N], added to F of
  eq 45 (opposes +y; the load cell, ``force_n`` and the load controller see it);
- ``mechanics(x, p, dx) -> 0.0``: extra forces on other masses, added to ``dx`` after every
  thesis rate (the nitrogen pistons);
- ``position(x, y, p) -> y_read``: the position transducer's reading [m] of the cage
  position ``y`` (the controller's feedback and ``position_m``);
- ``outputs(x, u, ps, p, out) -> 0.0``: the term's output channels; it may also rewrite
  the contract's channels (a sensor's offset or lag).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

#: Placeholders of a term's state, parameter and output offsets (bound per model).
S0 = 0
Q0 = 0
O0 = 0

HOOKS: tuple[str, ...] = (
    "supply", "drive", "flows", "spool", "rates", "force", "load", "mechanics", "position",
    "outputs",
)  # fmt: skip


@dataclass(frozen=True)
class Param:
    """A term's own parameter, set in the sheet's ``[terms.ID]`` table (SI ``unit``)."""

    name: str
    unit: str
    low: float
    high: float
    default: float
    description: str


@dataclass(frozen=True)
class Term:
    """A physics term the thesis model leaves out.

    ``sheet_entries`` are the sheet's own ``section.key`` entries the term reads (a valve
    section's per valve, ``fourth_stage.valve_b.overlap``); the term is active when one of
    them is non-zero or when the sheet names it in ``[terms.ID]``. ``params`` are its own
    parameters; ``block(value)`` turns SI values (``value(name)`` for sheet names and
    ``terms.ID.key``) into the term's entries of the parameter vector (``n_params`` of them).
    ``states`` and ``outputs`` name what it adds to the state vector and the output channels
    (extra columns of the model's Parquet). ``entries`` gives the physical bounds of the
    sheet entries it reads (``Param.name`` the entry's ``section.key``), for a fit
    (:func:`lfwbatch.sim.terms.fit_params`).
    """

    id: str
    description: str
    sheet_entries: tuple[str, ...]
    params: tuple[Param, ...]
    states: tuple[str, ...]
    outputs: tuple[str, ...]
    n_params: int
    block: Callable[[Callable[[str], float]], tuple[float, ...]]
    entries: tuple[Param, ...] = ()
