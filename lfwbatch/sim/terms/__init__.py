"""The registry of physics terms: optional physics the thesis model leaves out.

Each term is its own module (:mod:`lfwbatch.sim.terms.base` says what one holds). A
machine sheet names the terms it uses in ``[terms.ID]`` tables (their own parameters as
sheet entries); a term whose sheet entries are non-zero (``fourth_stage.overlap``) is
active without being named. :func:`lfwbatch.sim.terms.compose.compose` builds the model's
composition from the active terms.
"""

from __future__ import annotations

import dataclasses
import difflib

from lfwbatch.errors import MachineSheetError
from lfwbatch.machine.sheet import VALVE_SECTIONS, VALVES
from lfwbatch.sim.terms import (
    actuator_leakage,
    flow_force,
    pressure_sensor_lag,
    resonator_friction,
    seal_friction,
    sensor_gain,
    sensor_offset,
    spool_friction,
    spool_lap,
    structural_compliance,
    supply_drop,
    valve_hysteresis,
    valve_leakage,
    weld_hysteresis,
)
from lfwbatch.sim.terms.base import Param, Term

_MODULES = (
    spool_lap, valve_hysteresis, flow_force, supply_drop, seal_friction, sensor_gain,
    sensor_offset, actuator_leakage, resonator_friction, weld_hysteresis, spool_friction,
    pressure_sensor_lag, structural_compliance, valve_leakage,
)  # fmt: skip
#: Every term by id, in the order a model composes them.
TERMS: dict[str, Term] = {m.TERM.id: m.TERM for m in _MODULES}
MODULES = {m.TERM.id: m for m in _MODULES}


def nearest(name: str, choices: list[str] | tuple[str, ...], n: int = 3) -> str:
    """The ``n`` choices closest to ``name``, as text for an error message."""
    close = difflib.get_close_matches(name, choices, n=n, cutoff=0.0)
    return ", ".join(close)


def get_term(term_id: str, where: str = "the machine sheet") -> Term:
    """The term ``term_id``; an unknown id is a :class:`MachineSheetError` naming the
    nearest ids."""
    try:
        return TERMS[term_id]
    except KeyError:
        raise MachineSheetError(
            f"{where}: unknown physics term [terms.{term_id}]; known terms: "
            f"{nearest(term_id, tuple(TERMS))}"
        ) from None


def param(term: Term, key: str, where: str = "the machine sheet") -> Param:
    """The parameter ``key`` of ``term``; unknown: an error naming the term's parameters."""
    for prm in term.params:
        if prm.name == key:
            return prm
    valid = [p.name for p in term.params]
    raise MachineSheetError(
        f"{where}: terms.{term.id}.{key} is not a parameter of term {term.id!r}; "
        + (f"its parameters: {', '.join(valid)}" if valid else "it has none of its own")
        + (f" (it reads the sheet's {', '.join(term.sheet_entries)})" if term.sheet_entries else "")
    )


def fit_params(term: Term) -> tuple[Param, ...]:
    """Every parameter of ``term`` a fit may change, named as
    :meth:`lfwbatch.sim.value.Model.with_params` takes them: its own (``terms.ID.key``) and
    the sheet entries it reads (a valve-stage entry once per valve,
    ``fourth_stage.valve_a.overlap``), with units and physical bounds."""
    out = [dataclasses.replace(prm, name=f"terms.{term.id}.{prm.name}") for prm in term.params]
    for prm in term.entries:
        section, key = prm.name.split(".")
        if section in VALVE_SECTIONS:
            out += [dataclasses.replace(prm, name=f"{section}.{v}.{key}") for v in VALVES]
        else:
            out.append(prm)
    return tuple(out)


__all__ = ["MODULES", "TERMS", "Param", "Term", "fit_params", "get_term", "nearest", "param"]
