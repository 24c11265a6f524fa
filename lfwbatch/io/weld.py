"""The in-memory weld: one recording after reading, mapping, repair and resampling."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True, eq=False)
class Weld:
    """One weld recording in contract form.

    ``time_s`` [s] starts at 0 and increases strictly; ``channels`` maps contract channel
    names to float64 arrays of the same length in SI units; ``metadata`` is the contract's
    metadata object; ``processing`` records what was applied on read (for example
    ``"repair:max_gap_s=0.02"``) so that results can say so; ``filled`` marks the samples
    at which ``--repair`` filled a channel that drives the model (None: none); limits and
    diagnosis do not judge the model's run near them (:func:`lfwbatch.batch.residuals.residuals`).
    """

    time_s: np.ndarray
    channels: dict[str, np.ndarray]
    metadata: dict[str, Any]
    sample_rate_hz: float
    source: str = ""
    processing: tuple[str, ...] = field(default=())
    filled: np.ndarray | None = field(default=None, repr=False)

    @property
    def weld_id(self) -> str:
        return str(self.metadata["weld_id"])

    @property
    def component(self) -> str:
        return str(self.metadata["component"])

    @property
    def machine_id(self) -> str | None:
        """The welder the recording was made on (None when its metadata does not say)."""
        value = self.metadata.get("machine_id")
        return None if value is None or str(value) == "" else str(value)

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0]) if len(self.time_s) else 0.0

    def has(self, name: str) -> bool:
        return name in self.channels

    def __getitem__(self, name: str) -> np.ndarray:
        return self.channels[name]

    def same_as(self, other: Weld) -> bool:
        """True when both welds hold identical samples and metadata (NaN equal to NaN)."""
        return (
            self.metadata == other.metadata
            and self.sample_rate_hz == other.sample_rate_hz
            and np.array_equal(self.time_s, other.time_s)
            and self.channels.keys() == other.channels.keys()
            and all(
                np.array_equal(self.channels[k], other.channels[k], equal_nan=True)
                for k in self.channels
            )
        )
