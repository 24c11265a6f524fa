"""The model as a value: a composition (the thesis model plus named physics terms) and its
parameters, named by the machine sheet's own ``section.key`` names, plus the run options.

    model = load_model("lf60.toml")
    trial = model.with_params({"fourth_stage.valve_b.flow_constant": 1.47e-5})  # SI
    trial.to_sheet("calibrated.toml")          # the same sheet, the changed lines differ

Names: every sheet entry ``section.key`` (SI); every valve-stage entry per valve,
``pilot|third_stage|fourth_stage.valve_a|valve_b.key`` (a valve's own value: the section's
unless the sheet's ``[SECTION.valve_b]`` table overrides it); every active term's own
parameter ``terms.ID.key``. :meth:`Model.with_params` is the one way to change values: it
neither re-parses the sheet nor recompiles (the values are run-time entries of the
parameter vector). Setting a term's entry non-zero on a model without that term adds the
term, which is a new composition (compiled once, then cached on disk like any other).

:attr:`Model.key` identifies results: it hashes the model's equations (the sources of
:mod:`lfwbatch.sim` and its terms), the composition, every sheet value and term parameter
and the run options, so the results of two models never share a cache entry.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from lfwbatch.errors import MachineSheetError
from lfwbatch.io.weld import Weld
from lfwbatch.machine import Component, Machine, load_machine
from lfwbatch.machine import sheet as S
from lfwbatch.sim import params as P
from lfwbatch.sim.terms import TERMS, get_term, nearest, param

#: ETDRK4 steps per controller sample (lfwbatch.sim.integrate: one keeps a 17x margin).
DEFAULT_SUBSTEPS = 1


def _sheet_names(machine: Machine) -> dict[str, float]:
    """Every sheet entry and every valve's own valve-stage entry, by name [SI]."""
    out: dict[str, float] = {}
    for section in S.SECTIONS:
        for f in dataclasses.fields(S.SECTIONS[section]):
            out[f"{section}.{f.name}"] = getattr(getattr(machine, section), f.name)
    for section in S.VALVE_SECTIONS:
        for valve in S.VALVES:
            stage = machine.stage(section, valve)
            for f in dataclasses.fields(stage):
                if f"{section}.{f.name}" not in S.NOT_PER_VALVE:
                    out[f"{section}.{valve}.{f.name}"] = getattr(stage, f.name)
    return out


def _active_terms(machine: Machine, names: Mapping[str, float]) -> tuple[str, ...]:
    """Terms the sheet names in ``[terms.ID]`` or whose sheet entries are non-zero (for a
    valve-stage entry: either valve's own value), in registry order."""
    active = []
    for term_id, term in TERMS.items():
        on = term_id in machine.terms
        for entry in term.sheet_entries:
            section, key = entry.split(".")
            if section in S.VALVE_SECTIONS:
                on |= any(names[f"{section}.{v}.{key}"] != 0.0 for v in S.VALVES)
            else:
                on |= names[entry] != 0.0
        if on:
            active.append(term_id)
    return tuple(active)


def _check_terms(machine: Machine) -> None:
    """Every ``[terms.ID]`` names a known term and its known parameters within bounds."""
    problems = []
    for term_id, entries in machine.terms.items():
        term = get_term(term_id, f"machine sheet {machine.source}")
        for key, value in entries.items():
            prm = param(term, key, f"machine sheet {machine.source}")
            if not prm.low <= value <= prm.high:
                problems.append(
                    f"terms.{term_id}.{key}: {value:g} {prm.unit} is outside its bounds "
                    f"[{prm.low:g}, {prm.high:g}]"
                )
    if problems:
        raise MachineSheetError(f"machine sheet {machine.source}: " + "; ".join(problems))


@dataclass(frozen=True, eq=False)
class Model:
    """An immutable model: a machine sheet's values, the terms they switch on and the run
    options (``substeps`` ETDRK4 steps per controller sample; ``measured_supply``: drive the
    model with a recording's supply pressure). Build one with :func:`load_model`."""

    machine: Machine
    substeps: int = DEFAULT_SUBSTEPS
    measured_supply: bool = False

    @cached_property
    def sheet_params(self) -> dict[str, float]:
        """The sheet's names and values [SI] (not the terms' own parameters)."""
        return _sheet_names(self.machine)

    @cached_property
    def terms(self) -> tuple[str, ...]:
        """Ids of the model's physics terms, in the order they are composed."""
        return _active_terms(self.machine, self.sheet_params)

    @cached_property
    def params(self) -> dict[str, float]:
        """Every parameter by name [SI]: sheet entries, per-valve entries, terms' own."""
        out = dict(self.sheet_params)
        for term_id in self.terms:
            given = self.machine.terms.get(term_id, {})
            for prm in TERMS[term_id].params:
                out[f"terms.{term_id}.{prm.name}"] = given.get(prm.name, prm.default)
        return out

    @cached_property
    def composition(self):
        """The compiled pieces (:class:`lfwbatch.sim.model.Composition`) of this model."""
        from lfwbatch.sim.terms.compose import compose

        return compose(self.terms)

    @property
    def outputs(self) -> tuple[str, ...]:
        """The model's output channels: the contract's, then its terms' own."""
        return self.composition.outputs

    def value(self, name: str) -> float:
        """The SI value of parameter ``name``; an unknown name is an error naming the nearest."""
        try:
            return self.params[name]
        except KeyError:
            raise MachineSheetError(self._unknown(name)) from None

    def _unknown(self, name: str) -> str:
        return f"unknown model parameter {name!r}; nearest: {nearest(name, list(self._settable))}"

    @cached_property
    def _settable(self) -> dict[str, tuple[str, float, float] | None]:
        """Names ``with_params`` accepts: sheet names (None) and every registered term's
        own parameters ((unit, low, high))."""
        out: dict[str, tuple[str, float, float] | None] = dict.fromkeys(self.sheet_params)
        for term_id, term in TERMS.items():
            for prm in term.params:
                out[f"terms.{term_id}.{prm.name}"] = (prm.unit, prm.low, prm.high)
        return out

    def with_params(self, values: Mapping[str, float], note: str = "") -> Model:
        """A copy with parameters replaced by name (SI values, :attr:`params` names); no
        re-parse, no recompile. ``note`` becomes the changed entries' ``source`` in
        :meth:`to_sheet`. An unknown name or a non-physical value is an error naming it."""
        problems = []
        for name, value in values.items():
            if name not in self._settable:
                problems.append(self._unknown(name))
                continue
            v = float(value)
            bounds = self._settable[name]
            if bounds is None:
                parts = name.split(".")
                problem = S.entry_problem(f"{parts[0]}.{parts[-1]}", name, v)
            elif not bounds[1] <= v <= bounds[2]:
                problem = f"{name}: {v:g} {bounds[0]} is outside [{bounds[1]:g}, {bounds[2]:g}]"
            else:
                problem = None
            if problem:
                problems.append(problem)
        if problems:
            raise MachineSheetError("; ".join(problems))
        m = self.machine
        raw = copy.deepcopy(m.raw)
        sections: dict[str, dict[str, float]] = {}
        overrides = copy.deepcopy(m.valve_overrides)
        terms = copy.deepcopy(m.terms)
        for name, value in values.items():
            v = float(value)
            bounds = self._settable[name]
            S.set_entry(raw, name, v, note, bounds[0] if bounds else "1")
            parts = name.split(".")
            if parts[0] == "terms":
                terms.setdefault(parts[1], {})[parts[2]] = v
            elif len(parts) == 3:
                overrides.setdefault(parts[0], {}).setdefault(parts[1], {})[parts[2]] = v
            else:
                sections.setdefault(parts[0], {})[parts[1]] = v
        changed = {s: dataclasses.replace(getattr(m, s), **kv) for s, kv in sections.items()}
        machine = dataclasses.replace(m, **changed, raw=raw, valve_overrides=overrides, terms=terms)
        return dataclasses.replace(self, machine=machine)

    def with_terms(self, *term_ids: str) -> Model:
        """A copy that also composes the terms ``term_ids`` (named in ``[terms.ID]`` tables),
        so their values can be changed from zero without another composition (a fit from
        zero starts here). An unknown id is an error naming the nearest."""
        raw = copy.deepcopy(self.machine.raw)
        terms = copy.deepcopy(self.machine.terms)
        for term_id in term_ids:
            get_term(term_id, "with_terms")
            raw.setdefault("terms", {}).setdefault(term_id, {})
            terms.setdefault(term_id, {})
        machine = dataclasses.replace(self.machine, raw=raw, terms=terms)
        return dataclasses.replace(self, machine=machine)

    @cached_property
    def key(self) -> str:
        """Identity of this model's results (16 hex digits): equations, composition, every
        parameter value and the run options."""
        from lfwbatch.sim.version import model_version

        blob = json.dumps(
            {
                "equations": model_version(),
                "terms": list(self.terms),
                "sheet": self.machine.sha256,
                "params": sorted(self.params.items()),
                "substeps": self.substeps,
                "measured_supply": self.measured_supply,
            },
            sort_keys=True,
        )
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def to_sheet(self, path: str | Path) -> Path:
        """Write this model's sheet to ``path`` in the input's format (atomically): the
        same sections, keys and comments, changed entries on their own lines."""
        from lfwbatch.io.store import atomic_write_text
        from lfwbatch.machine.writer import sheet_text

        return atomic_write_text(path, sheet_text(self.machine))

    def stage(self, section: str, valve: str) -> Any:
        """Valve ``valve``'s effective ``section`` (:meth:`lfwbatch.machine.Machine.stage`),
        e.g. ``model.stage("fourth_stage", "valve_b").flow_constant``."""
        return self.machine.stage(section, valve)

    def vector(
        self, component: Component, amplitude_m: float, frequency_hz: float, forge_set_n: float
    ) -> np.ndarray:
        """The parameter vector of one weld: the thesis model's entries
        (:func:`lfwbatch.sim.params.pack`) and each term's block after them."""
        base = P.pack(self.machine, component, amplitude_m, frequency_hz, forge_set_n)
        blocks = [TERMS[t].block(self.value) for t in self.terms]
        out = np.concatenate([base, *(np.asarray(b, dtype=np.float64) for b in blocks)])
        if not np.all(np.isfinite(out)):
            raise MachineSheetError(
                f"machine sheet {self.machine.source}: a term's parameter is not finite "
                f"({', '.join(self.terms)})"
            )
        return out

    def weld_vector(self, weld: Weld) -> np.ndarray:
        """The parameter vector for a recorded weld: its component's recipe and its set
        points (the metadata's, else the recipe's)."""
        comp = self.machine.component(weld.component)
        md = weld.metadata
        return self.vector(
            comp,
            amplitude_m=float(md.get("amplitude_m", comp.amplitude_m)),
            frequency_hz=float(md.get("frequency_hz", comp.frequency_hz)),
            forge_set_n=float(md.get("forge_force_n", comp.forge_force_n)),
        )


def model_from_machine(
    machine: Machine, substeps: int = DEFAULT_SUBSTEPS, measured_supply: bool = False
) -> Model:
    """The model of an already loaded sheet (its ``[terms.ID]`` tables checked)."""
    _check_terms(machine)
    if int(substeps) < 1:
        raise MachineSheetError(f"substeps must be 1 or more, got {substeps}")
    return Model(machine, int(substeps), bool(measured_supply))


def load_model(
    sheet: str | Path | None = None,
    *,
    substeps: int = DEFAULT_SUBSTEPS,
    measured_supply: bool = False,
) -> Model:
    """The model of machine sheet ``sheet`` (None: the packaged LF60 sheet)."""
    return model_from_machine(load_machine(sheet), substeps, measured_supply)
