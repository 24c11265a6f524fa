"""The held-out split and the score of a parameter set on welds the fit never saw.

Split (deterministic, independent of the order the files are given in): the welds are put
in time order (``started_at`` as an instant, whatever its UTC offset, then ``weld_id``);
the ``K`` held-out welds are then taken one at a time as the latest weld of the component
that has most welds left in the fit set (ties: the component's name), never a component's
last fit weld, so every held-out weld's component is also fitted (its pre-charge is then
calibrated). Holding out the latest welds scores the calibration as it will be used: on
welds made after it.

Score: NRMSE per signal (thesis eq 1, RMS(recording − model) / RMS(recording), as
:func:`lfwbatch.metrics.nrmse`) over all samples of the held-out welds pooled, and the
fit's own objective (sum of squares of the normalised residual vector,
:mod:`lfwbatch.calibrate.residual`, the held-out welds' transducer calibration taken out
as the fit's is) on them, which decides whether the calibrated sheet is written.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import datetime

import numpy as np

from lfwbatch.batch.simulate import SimulateOptions
from lfwbatch.calibrate.evaluate import Prepared, machine_of, model_at
from lfwbatch.calibrate.residual import weld_residual
from lfwbatch.calibrate.transducers import without_calibration
from lfwbatch.errors import LfwError
from lfwbatch.machine import Machine
from lfwbatch.sim.run import SimResult


@dataclass(frozen=True)
class WeldRef:
    """What the split needs of a weld."""

    path: str
    weld_id: str
    component: str
    started_at: str


def time_order(weld: WeldRef) -> tuple[float, str]:
    """Sort key of ``weld``: its start as a UTC instant [s], then its id. The text of
    ``started_at`` does not sort in time when the offsets differ (``+02:00`` in summer,
    ``+01:00`` in winter, ``Z``); one that is no ISO 8601 time goes first."""
    try:
        instant = datetime.fromisoformat(weld.started_at).timestamp()
    except ValueError:
        instant = -math.inf
    return instant, weld.weld_id


def one_machine(machines: Mapping[str, str | None], command: str) -> None:
    """Refuse welds (file -> ``machine_id``, None: not known) of more than one welder: a
    calibrated sheet describes one (screened together, one machine's fault-free welds
    stood out as "not fault-free"). The message names the files of all but the most common
    machine and asks to run ``command`` on each machine's welds."""
    files: dict[str, list[str]] = {}
    for path, machine in machines.items():
        if machine is not None:
            files.setdefault(machine, []).append(path)
    if len(files) > 1:
        most = max(sorted(files), key=lambda m: len(files[m]))
        each = "; ".join(
            f"{m}: {len(f)} weld(s)" + ("" if m == most else f" ({', '.join(f)})")
            for m, f in sorted(files.items())
        )
        raise LfwError(
            f"the welds are of {len(files)} machines ({each}): a calibrated sheet describes "
            f"one welder. Fix: {command} the welds of each machine_id on their own"
        )


def default_held_out(n: int) -> int:
    """A quarter of the welds, at least one."""
    return max(1, n // 4)


def split(welds: Sequence[WeldRef], k: int) -> tuple[list[WeldRef], list[WeldRef]]:
    """(fit, held out), each in time order (see module docstring)."""
    ordered = sorted(welds, key=time_order)
    if k < 1 or k >= len(ordered):
        raise LfwError(
            f"--held-out must be between 1 and {len(ordered) - 1} for {len(ordered)} welds, got {k}"
        )
    fit = list(ordered)
    held: list[WeldRef] = []
    for _ in range(k):
        left = Counter(w.component for w in fit)
        choices = sorted((c for c, n in left.items() if n >= 2), key=lambda c: (-left[c], c))
        if not choices and not held:
            counts = Counter(w.component for w in ordered)
            raise LfwError(
                "no weld can be held out: every component has a single weld ("
                + ", ".join(f"{c}: {n}" for c, n in sorted(counts.items()))
                + "), and a held-out weld's component must keep a weld in the fit; give at "
                "least two welds of one component"
            )
        if not choices:
            raise LfwError(
                f"--held-out {k}: only {len(held)} weld(s) can be held out so that every "
                "held-out weld's component keeps a weld in the fit; give more welds or a "
                "smaller --held-out"
            )
        pick = next(w for w in reversed(fit) if w.component == choices[0])
        fit.remove(pick)
        held.append(pick)
    return fit, sorted(held, key=time_order)


@dataclass(frozen=True, eq=False)
class Score:
    """NRMSE per signal (fraction) and the objective over the held-out welds, with the
    model runs (for the report's overlay)."""

    nrmse: dict[str, float]
    objective: float
    runs: tuple[SimResult, ...]


def score(
    welds: Sequence[Prepared],
    machine: Machine,
    values: Mapping[str, float],
    options: SimulateOptions,
    transducers: bool = True,
    full_band: bool = False,
) -> Score:
    """Run every weld at ``values`` and score it; a failed run is an error naming it.
    ``transducers``: the objective with the transducers' calibration taken out;
    ``full_band``: with the high bands (:mod:`lfwbatch.calibrate.residual`)."""
    err2: Counter[str] = Counter()
    act2: Counter[str] = Counter()
    residuals, calibration = [], []
    runs = []
    for prep in welds:
        result = model_at(prep.weld, machine, values, options, prep.forging_start_s)
        if not result.ok:
            raise LfwError(f"weld {prep.weld.weld_id}: simulation failed: {result.reason}")
        r, columns = weld_residual(prep.plan, result.channels, machine_of(prep.weld), full_band)
        residuals.append(r)
        calibration.append(columns)
        runs.append(result)
        for s in prep.plan.signals:
            a, m = prep.weld[s], result.channels[s]
            ok = np.isfinite(a)
            err2[s] += float(np.sum((a[ok] - m[ok]) ** 2))
            act2[s] += float(np.sum(a[ok] ** 2))
    signals = [s for s in welds[0].plan.signals if act2[s] > 0] if welds else []
    pooled = {s: float(np.sqrt(err2[s] / act2[s])) for s in signals}
    if transducers:
        residuals = without_calibration(residuals, calibration)
    objective = sum(float(r @ r) for r in residuals)
    return Score(pooled, objective, tuple(runs))
