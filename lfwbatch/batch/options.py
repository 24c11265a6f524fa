"""What every batch command needs besides its files: the sheet, read options, model options.

Kept apart from :mod:`lfwbatch.batch.simulate` so that code which only decides what to do
(the nightly's planning, for one) does not import the model and the numerical stack.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache

from lfwbatch.io.options import ReadOptions
from lfwbatch.machine import Machine, load_machine


@dataclass(frozen=True)
class SimulateOptions:
    """What a batch simulation needs besides the files (picklable for worker processes);
    ``substeps`` [1] ETDRK4 steps per controller sample, the model's default
    (:data:`lfwbatch.sim.value.DEFAULT_SUBSTEPS`) unless given."""

    machine_path: str | None = None
    read: ReadOptions = field(default_factory=ReadOptions)
    measured_supply: bool = False
    substeps: int = 1
    reuse: bool = True


@cache
def machine_for(path: str | None) -> Machine:
    """The machine sheet, loaded once per worker process."""
    return load_machine(path)
