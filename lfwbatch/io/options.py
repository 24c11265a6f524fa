"""What to apply when a weld is read: channel map, metadata defaults, repair, resampling."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lfwbatch.errors import LfwError
from lfwbatch.io.channel_map import ChannelMap, load_channel_map
from lfwbatch.io.metadata import parse_assignments

#: Longest NaN run ``--repair`` fills by default, and the longest run a check tolerates [s].
DEFAULT_REPAIR_MAX_GAP_S = 0.02
#: The contract's lowest sample rate [Hz].
MIN_SAMPLE_RATE_HZ = 500.0


@dataclass(frozen=True)
class ReadOptions:
    """Options of :func:`lfwbatch.io.recording.read_weld`.

    ``meta_defaults`` fill metadata keys a file lacks (they win over the channel map's
    ``[metadata]``; the file's own metadata wins over both). ``repair_max_gap_s`` [s]: None
    leaves NaN runs alone, a number interpolates runs up to that length. ``resample_hz``
    [Hz]: None keeps the recorded grid, a number resamples onto a uniform grid.
    ``max_nan_run_s`` [s] is the repair limit when not repairing: NaN runs longer than the
    limit make a weld unusable, shorter ones are warnings.
    """

    channel_map: ChannelMap | None = None
    meta_defaults: Mapping[str, Any] = field(default_factory=dict)
    repair_max_gap_s: float | None = None
    resample_hz: float | None = None
    max_nan_run_s: float = DEFAULT_REPAIR_MAX_GAP_S

    def __post_init__(self) -> None:
        for gap in (self.repair_max_gap_s, self.max_nan_run_s):
            if gap is not None and not (
                isinstance(gap, int | float) and math.isfinite(gap) and gap > 0
            ):
                raise LfwError(
                    f"--repair-max-gap must be a positive number of seconds, got {gap!r}"
                )
        rate = self.resample_hz
        if rate is not None and not (
            isinstance(rate, int | float) and math.isfinite(rate) and rate >= MIN_SAMPLE_RATE_HZ
        ):
            raise LfwError(
                f"--resample must be a rate of at least {MIN_SAMPLE_RATE_HZ:g} Hz "
                f"(the contract's minimum), got {rate!r}"
            )

    @property
    def nan_limit_s(self) -> float:
        """The repair limit [s]: the longest NaN run accepted in a usable weld."""
        return self.repair_max_gap_s if self.repair_max_gap_s is not None else self.max_nan_run_s

    def defaults(self) -> dict[str, Any]:
        """Metadata defaults: the channel map's, overridden by ``meta_defaults``."""
        base = dict(self.channel_map.metadata) if self.channel_map is not None else {}
        base.update(self.meta_defaults)
        return base


def read_options(
    channels: str | Path | None = None,
    meta: Iterable[str] | None = None,
    repair: bool = False,
    repair_max_gap_s: float = DEFAULT_REPAIR_MAX_GAP_S,
    resample_hz: float | None = None,
) -> ReadOptions:
    """ReadOptions from command-line values (``--channels``, ``--meta K=V``, ``--repair``,
    ``--repair-max-gap`` [s], ``--resample`` [Hz])."""
    return ReadOptions(
        channel_map=load_channel_map(channels) if channels is not None else None,
        meta_defaults=parse_assignments(meta or ()),
        repair_max_gap_s=repair_max_gap_s if repair else None,
        resample_hz=resample_hz,
        max_nan_run_s=repair_max_gap_s,
    )
