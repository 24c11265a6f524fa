"""The machine sheet's optional ``[prediction]`` section: the site's flow-difference limit.

::

    [prediction]
    flow_difference_limit = { value = 1.6, unit = "l/min", source = "site: instability of 2024-05" }

``value`` is in l/min of ``trend_l_min`` (the change of the 4th-stage flow difference
from the machine's healthy baseline). The section is optional; any other key in it is an error.
"""

from __future__ import annotations

import math
from typing import Any

from lfwbatch.errors import MachineSheetError
from lfwbatch.machine import Machine

SECTION = "prediction"
KEYS = ("flow_difference_limit",)
UNIT = "l/min"


def sheet_limit(machine: Machine) -> float | None:
    """The sheet's ``prediction.flow_difference_limit`` [l/min], or None when absent."""
    table: Any = machine.raw.get(SECTION)
    if table is None:
        return None
    where = f"machine sheet {machine.source}: [{SECTION}]"
    if not isinstance(table, dict):
        raise MachineSheetError(f"{where} must be a table")
    unknown = [k for k in table if k not in KEYS]
    if unknown:
        raise MachineSheetError(
            f"{where}: unknown key(s) {', '.join(unknown)}; valid: {', '.join(KEYS)}"
        )
    entry = table.get("flow_difference_limit")
    if entry is None:
        return None
    if not isinstance(entry, dict) or entry.get("unit") != UNIT:
        raise MachineSheetError(
            f'{where}.flow_difference_limit must be {{ value = 1.6, unit = "{UNIT}" }}'
        )
    value = entry.get("value")
    if (
        isinstance(value, bool)
        or not isinstance(value, int | float)
        or not (math.isfinite(value) and value > 0)
    ):
        raise MachineSheetError(
            f"{where}.flow_difference_limit: value must be a positive number of l/min, got {value!r}"
        )
    return float(value)
