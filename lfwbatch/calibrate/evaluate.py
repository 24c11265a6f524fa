"""The model at given parameter values for one weld, and the residual task run in workers.

:func:`model_at` is the one place where calibration turns parameter values into a model
run; everything else goes through it. It changes values through the sheet
(``Machine.with_values``, a re-parse of a few milliseconds against a run of tens) rather
than ``Model.with_params``, because calibration also fits numbers of a component's recipe
(``components.NAME.resonator_precharge_pa``), which are not model parameters. Workers keep each weld read, its phases
and its residual plan between tasks (:func:`prepared`), so a Jacobian sends only the
parameter vector to a worker and gets one residual vector back.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from lfwbatch.batch.simulate import SimulateOptions, forging_start, machine_for, read_for
from lfwbatch.calibrate.residual import ResidualPlan, plan_residuals, weld_residual
from lfwbatch.calibrate.transducers import TransducerColumns
from lfwbatch.errors import LfwError
from lfwbatch.io.phases import WeldPhases, detect_phases
from lfwbatch.io.weld import Weld
from lfwbatch.machine import Machine
from lfwbatch.sim.run import SimResult, simulate_weld
from lfwbatch.sim.value import model_from_machine


def model_at(
    weld: Weld,
    machine: Machine,
    values: Mapping[str, float],
    options: SimulateOptions,
    forging_start_s: float | None,
) -> SimResult:
    """The trace-driven model of ``weld`` with the sheet's ``values`` replaced (SI, keyed
    ``section.key`` / ``components.NAME.key``)."""
    model = model_from_machine(
        machine.with_values(dict(values)) if values else machine,
        options.substeps,
        options.measured_supply,
    )
    return simulate_weld(weld, model, forging_start_s=forging_start_s)


@dataclass(frozen=True, eq=False)
class Prepared:
    """A weld read once per process with what every evaluation of it needs."""

    weld: Weld
    phases: WeldPhases
    plan: ResidualPlan
    forging_start_s: float | None


_PREPARED: dict[tuple[str, str], Prepared] = {}


def prepared(path: str, options: SimulateOptions) -> Prepared:
    """The weld at ``path`` read with ``options`` (cached in this process)."""
    key = (path, repr(options))
    if key not in _PREPARED:
        weld = read_for(path, options)
        phases = detect_phases(weld)
        plan = plan_residuals(weld, phases, machine_for(options.machine_path))
        _PREPARED[key] = Prepared(weld, phases, plan, forging_start(weld))
    return _PREPARED[key]


@dataclass(frozen=True)
class Problem:
    """What a worker needs to evaluate residuals: read/run options and the parameters'
    names and scales (x · scale = SI value). The first ``len(names) − len(per_weld)``
    entries of x are shared by every weld; then each name of ``per_weld`` (the last
    names) has one entry per weld, ``welds`` of them, weld after weld."""

    options: SimulateOptions
    names: tuple[str, ...]
    scales: tuple[float, ...]
    per_weld: tuple[str, ...] = ()
    welds: int = 1
    #: Whether the transducers' own calibration is taken out (:mod:`~lfwbatch.calibrate.transducers`).
    transducers: bool = True
    #: Whether the residual has the high bands too (:mod:`~lfwbatch.calibrate.residual`).
    full_band: bool = False

    @property
    def shared(self) -> int:
        return len(self.names) - len(self.per_weld)

    def size(self) -> int:
        """Length of x."""
        return self.shared + len(self.per_weld) * self.welds

    def index(self, name_index: int, weld: int) -> int:
        """Where name ``name_index`` sits in x for weld ``weld``."""
        if name_index < self.shared:
            return name_index
        return self.shared + (name_index - self.shared) * self.welds + weld

    def values(self, x: np.ndarray, weld: int = 0) -> dict[str, float]:
        """The SI values weld ``weld`` is run with."""
        return {
            n: float(x[self.index(i, weld)]) * s
            for i, (n, s) in enumerate(zip(self.names, self.scales, strict=True))
        }


@dataclass(frozen=True)
class Evaluation:
    """One task's answer: the residual vector of weld ``path`` at ``x`` (None on failure),
    and what its transducers' calibration is fitted on."""

    key: tuple[int, int]
    path: str
    residual: np.ndarray | None
    reason: str = ""
    cpu_s: float = 0.0
    transducers: TransducerColumns | None = None


def residual_task(
    item: tuple[tuple[int, int], str, tuple[float, ...]], problem: Problem
) -> Evaluation:
    """Evaluate one (key, weld path, x) in a worker; a failed run or bad weld is reported."""
    key, path, x = item
    t0 = time.process_time()
    try:
        prep = prepared(path, problem.options)
        machine = machine_for(problem.options.machine_path)
        values = problem.values(np.asarray(x), key[1])
        result = model_at(prep.weld, machine, values, problem.options, prep.forging_start_s)
    except LfwError as exc:
        return Evaluation(key, path, None, str(exc))
    if not result.ok:
        return Evaluation(key, path, None, f"simulation failed: {result.reason}")
    r, transducers = weld_residual(
        prep.plan, result.channels, machine_of(prep.weld), problem.full_band
    )
    if not np.all(np.isfinite(r)):
        return Evaluation(key, path, None, "simulation gave non-finite outputs")
    return Evaluation(
        key, path, r, cpu_s=time.process_time() - t0,
        transducers=transducers if problem.transducers else None,
    )  # fmt: skip


def machine_of(weld: Weld) -> str:
    """The weld's machine id ("" when the recording does not say): whose sensors it has."""
    return str(weld.metadata.get("machine_id") or "")
