"""Runs of the model at given parameter values on many welds, in worker processes.

Discovery composes one model with every candidate term (:meth:`Model.with_terms`, their
values at zero: the model as the sheet gives it), so that switching a candidate on changes
values only and never compiles a new composition. Each worker reads a weld once
(:func:`lfwbatch.calibrate.evaluate.prepared`: the usability gate, phases, the residual
plan) and keeps it; a task sends a path and a few values and gets discovery's residual
vector (:func:`lfwbatch.discover.phase_free.objective`: the calibration's normalised
residual, contact and forging reduced to their offset and trend) back, in the order
given, for any ``jobs``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache

import numpy as np

from lfwbatch.batch.simulate import SimulateOptions
from lfwbatch.calibrate.evaluate import Prepared, prepared
from lfwbatch.discover.phase_free import objective
from lfwbatch.errors import LfwError
from lfwbatch.io.options import ReadOptions
from lfwbatch.sim.run import SimResult, simulate_weld
from lfwbatch.sim.value import Model, load_model


@dataclass(frozen=True)
class Setup:
    """What a worker needs: the sheet (None: the packaged one), the terms composed, read
    options (picklable)."""

    sheet: str | None
    terms: tuple[str, ...]
    read: ReadOptions = field(default_factory=ReadOptions)

    @property
    def options(self) -> SimulateOptions:
        return SimulateOptions(machine_path=self.sheet, read=self.read)


@cache
def _model(sheet: str | None, terms: tuple[str, ...]) -> Model:
    return load_model(sheet).with_terms(*terms)


def model_for(setup: Setup) -> Model:
    """The sheet's model with every term of ``setup`` composed (once per process)."""
    return _model(setup.sheet, setup.terms)


def weld(path: str, setup: Setup) -> Prepared:
    """The weld at ``path`` read once per process (through the usability gate)."""
    return prepared(path, setup.options)


def run(path: str, values: Mapping[str, float], setup: Setup) -> SimResult:
    """The model at ``values`` [SI, model names] beside the weld at ``path``."""
    prep = weld(path, setup)
    model = model_for(setup)
    if values:
        model = model.with_params(dict(values))
    return simulate_weld(prep.weld, model, forging_start_s=prep.forging_start_s)


def _task(path: str, values: dict[str, float], setup: Setup) -> np.ndarray | None:
    """The residual vector of one run; None when the run fails or is not finite."""
    try:
        result = run(path, values, setup)
    except LfwError:
        return None
    if not result.ok:
        return None
    r = objective(weld(path, setup).plan, result.channels)
    return r if np.all(np.isfinite(r)) else None


def residuals(
    items: Sequence[tuple[str, Mapping[str, float]]], setup: Setup, jobs: int = 1
) -> list[np.ndarray | None]:
    """Residual vectors of (path, values) items, in their order (None: a failed run)."""
    todo = [(p, dict(v)) for p, v in items]
    if jobs <= 1 or len(todo) <= 1:
        return [_task(p, v, setup) for p, v in todo]
    from joblib import Parallel, delayed

    return list(Parallel(n_jobs=jobs, backend="loky")(delayed(_task)(p, v, setup) for p, v in todo))
