"""Repair on read: fill short NaN runs, resample onto a uniform grid (vectorised numpy).

Neither touches the user's files; :mod:`lfwbatch.io.recording` records both in
``Weld.processing`` (``repair:max_gap_s=0.02:filled=12``, ``resample:rate_hz=2048``).

Only the channels that drive the model are filled (:data:`REPAIRED`): the simulation needs
every sample of them. A lost sample of any other channel stays NaN and is left out of every
comparison (validation, limits, diagnosis), so no recorded sample that was not measured is
compared: interpolated across a few milliseconds of a 50 Hz oscillation, a linear fill is
off by a large part of the amplitude, which the spike detector read as a loose connection
(FC4). Where an input was filled, limits and diagnosis also leave the model's run near the
fill unjudged (:func:`lfwbatch.batch.residuals.near_filled`).
The command, a smooth sine, is filled by a natural cubic through the samples either side
(:data:`SPLINE_SIDE`; across 4.9 ms of a 50 Hz sine at most 2.4 % of the amplitude, where
a straight line is up to 33 % off); the forge force by a straight line; the control mode holds the
sample before the gap (at the first samples, the first one recorded).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from lfwbatch.errors import RecordingError
from lfwbatch.io.weld import Weld


def runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start indices and lengths [samples] of the runs of True in a boolean array."""
    padded = np.concatenate(([False], np.asarray(mask, dtype=bool), [False]))
    edges = np.flatnonzero(padded[1:] != padded[:-1])
    starts, ends = edges[0::2], edges[1::2]
    return starts, ends - starts


def max_run_samples(max_gap_s: float, sample_rate_hz: float) -> int:
    """Longest NaN run [samples] that is at most ``max_gap_s`` [s] long at the rate [Hz]."""
    return int(np.floor(max_gap_s * sample_rate_hz + 1e-9))


#: The channels :func:`repair_channels` fills (the model's inputs), and how.
REPAIRED: dict[str, str] = {
    "command_position_m": "cubic",
    "forge_force_n": "linear",
    "control_mode": "hold",
}
#: Valid samples on each side of a gap that its cubic fill passes through.
SPLINE_SIDE = 8


def fill_gaps(values: np.ndarray, max_samples: int, how: str = "linear") -> tuple[np.ndarray, int]:
    """Fill the NaN runs of at most ``max_samples`` samples: ``"linear"`` (a straight
    line between the neighbours), ``"cubic"`` (a natural cubic through :data:`SPLINE_SIDE`
    valid samples on each side) or ``"hold"`` (the sample before the gap).

    Runs touching the first or last sample have only one neighbour and stay NaN, as do
    longer runs; but a held state takes that neighbour (a mode column whose first sample
    was lost starts in the mode of its first recorded one). Returns the repaired copy and
    the number of samples filled.
    """
    nan = np.isnan(values)
    if not nan.any() or max_samples < 1 or nan.all():
        return values, 0
    starts, lengths = runs(nan)
    fillable = lengths <= max_samples
    if how != "hold":  # a signal needs both neighbours
        fillable &= (starts > 0) & (starts + lengths < len(values))
    if not fillable.any():
        return values, 0
    fill = np.zeros(len(values) + 1, dtype=np.int64)
    np.add.at(fill, starts[fillable], 1)
    np.add.at(fill, starts[fillable] + lengths[fillable], -1)
    fill_mask = np.cumsum(fill[:-1]) > 0
    index = np.arange(len(values))
    good = ~nan
    out = values.copy()
    if how == "hold":
        first = int(np.argmax(good))  # a leading run holds the first recorded sample
        before = np.maximum.accumulate(np.where(good, index, first))
        out[fill_mask] = values[before[fill_mask]]
    elif how not in ("cubic", "linear"):
        raise ValueError(f"fill_gaps: unknown method {how!r}; use 'linear', 'cubic' or 'hold'")
    elif how == "cubic":
        from scipy.interpolate import CubicSpline

        valid = index[good]
        for a, n in zip(starts[fillable], lengths[fillable], strict=True):
            k = np.searchsorted(valid, a)
            near = valid[max(k - SPLINE_SIDE, 0) : k + SPLINE_SIDE]
            gap = np.arange(a, a + n)
            out[gap] = CubicSpline(near, values[near], bc_type="natural")(gap)
    else:
        out[fill_mask] = np.interp(index[fill_mask], index[good], values[good])
    return out, int(fill_mask.sum())


def repair_channels(
    channels: dict[str, np.ndarray], max_gap_s: float, sample_rate_hz: float
) -> tuple[dict[str, np.ndarray], int, np.ndarray | None]:
    """:func:`fill_gaps` on the channels of :data:`REPAIRED` (each as it says), runs up to
    ``max_gap_s`` [s]; every other channel as it is. Returns the channels, the total number
    of samples filled and the samples at which any channel was filled (None: none)."""
    limit = max_run_samples(max_gap_s, sample_rate_hz)
    out, total, mask = dict(channels), 0, None
    for name, how in REPAIRED.items():
        if name in channels:
            out[name], filled = fill_gaps(channels[name], limit, how)
            if filled:
                total += filled
                was = np.isnan(channels[name]) & ~np.isnan(out[name])
                mask = was if mask is None else mask | was
    return out, total, mask


def resample_mask(time_s: np.ndarray, mask: np.ndarray | None, rate_hz: float) -> np.ndarray | None:
    """A sample mask (:attr:`Weld.filled`) on :func:`resample`'s grid: a new sample is
    marked when a sample it depends on is."""
    if mask is None:
        return None
    _, out = resample(time_s, {"m": mask.astype(np.float64)}, rate_hz)
    return out["m"] > 0.0


#: Channels resampled by holding the previous sample instead of interpolating (states).
HOLD_CHANNELS: tuple[str, ...] = ("control_mode",)


def uniform_grid(duration_s: float, rate_hz: float) -> np.ndarray:
    """``0, 1/rate, ...`` up to ``duration_s`` [s] inclusive (within 1e-9 of a step)."""
    n = int(np.floor(duration_s * rate_hz + 1e-9)) + 1
    return np.arange(n, dtype=np.float64) / rate_hz


def resample(
    time_s: np.ndarray, channels: dict[str, np.ndarray], rate_hz: float
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Channels on a uniform grid at ``rate_hz`` [Hz] from 0 to the last time stamp.

    Linear interpolation between the two neighbouring samples; a new sample is NaN when a
    neighbour it depends on is NaN (a sample landing exactly on an old one takes its value).
    ``control_mode`` holds the previous sample. ``time_s`` must increase strictly.
    """
    grid = uniform_grid(float(time_s[-1] - time_s[0]), rate_hz) + time_s[0]
    left = np.clip(np.searchsorted(time_s, grid, side="right") - 1, 0, len(time_s) - 1)
    right = np.minimum(left + 1, len(time_s) - 1)
    span = time_s[right] - time_s[left]
    frac = np.divide(grid - time_s[left], span, out=np.zeros_like(grid), where=span > 0)
    exact = frac <= 0.0
    out = {}
    for name, values in channels.items():
        if name in HOLD_CHANNELS:
            out[name] = values[left]
            continue
        v0, v1 = values[left], values[right]
        out[name] = np.where(exact, v0, v0 + frac * (v1 - v0))
    return grid - time_s[0], out


#: Rates closer than this [1] are the same rate (no resampling).
SAME_RATE_TOLERANCE = 1e-3


def same_rate(a_hz: float, b_hz: float) -> bool:
    """True when two sample rates [Hz] agree within :data:`SAME_RATE_TOLERANCE`."""
    return abs(a_hz - b_hz) <= SAME_RATE_TOLERANCE * max(a_hz, b_hz)


def resample_weld(weld: Weld, rate_hz: float) -> Weld:
    """``weld`` on a uniform grid at ``rate_hz`` [Hz] (:func:`resample`, linear), with
    ``resample:rate_hz=R:from=F`` added to its processing; unchanged at the same rate.

    Linear interpolation without an anti-alias filter: downsampling keeps each channel's
    sensor noise per sample, which is what a recorder at the lower rate also sees."""
    if same_rate(weld.sample_rate_hz, rate_hz):
        return weld
    time_s, channels = resample(weld.time_s, weld.channels, rate_hz)
    metadata = dict(weld.metadata)
    if "sample_rate_hz" in metadata:
        metadata["sample_rate_hz"] = float(rate_hz)
    note = f"resample:rate_hz={rate_hz:g}:from={weld.sample_rate_hz:g}"
    return dataclasses.replace(
        weld, time_s=time_s, channels=channels, metadata=metadata,
        sample_rate_hz=float(rate_hz), processing=weld.processing + (note,),
        filled=resample_mask(weld.time_s, weld.filled, rate_hz),
    )  # fmt: skip


def whole_multiple(fast_hz: float, slow_hz: float) -> bool:
    """True when ``fast_hz`` is a whole multiple of ``slow_hz`` [Hz] (within
    :data:`SAME_RATE_TOLERANCE`), so that every slow sample falls on a fast one."""
    ratio = fast_hz / slow_hz
    return round(ratio) >= 1 and abs(ratio - round(ratio)) <= SAME_RATE_TOLERANCE * ratio


def recorded_rate(weld: Weld) -> float:
    """The rate [Hz] ``weld`` was recorded at: its first resampling's ``from`` (``--resample``
    on read, :func:`resample_weld`), else its own."""
    for note in weld.processing:
        if note.startswith("resample:") and ":from=" in note:
            return float(note.rsplit(":from=", 1)[1])
    return weld.sample_rate_hz


def check_onto_rate(name: str, rate_hz: float, onto_hz: float, learnt: str) -> None:
    """Raise a RecordingError, saying what to do, when a weld (``name``) at ``rate_hz`` [Hz]
    cannot be compared with limits (``learnt``: which) learnt at ``onto_hz``: a slower rate,
    or one that is no whole multiple of it. Interpolation invents the values between
    recorded samples, slower recordings lose every oscillation's peaks, and at a rate that is
    no whole multiple (10 kHz onto 2048 Hz) the mix of neighbours changes from sample to
    sample, which the servo-drive and force residuals and the spike detector read as a fault
    (docs/archives.md gives the measurement)."""
    if rate_hz < onto_hz and not same_rate(rate_hz, onto_hz):
        raise RecordingError(
            f"{name}: recorded at {rate_hz:g} Hz, below the {onto_hz:g} Hz {learnt} were "
            f"learnt at; a slower recording cannot be compared with them: use limits learnt "
            f"from welds at {rate_hz:g} Hz (build them into another database), or record at "
            "the database's rate"
        )
    if not whole_multiple(rate_hz, onto_hz):
        raise RecordingError(
            f"{name}: recorded at {rate_hz:g} Hz, which is not a whole multiple of the "
            f"{onto_hz:g} Hz {learnt} were learnt at; resampled, every sample would fall "
            "between two recorded ones and a healthy weld would trip the limits: use limits "
            f"learnt from welds at {rate_hz:g} Hz (build them into another database), or "
            f"export at a whole multiple of {onto_hz:g} Hz"
        )


def onto_rate(weld: Weld, rate_hz: float, learnt: str) -> Weld:
    """``weld`` brought onto the rate [Hz] its limits (``learnt``: which) were learnt at.

    A weld recorded at a whole multiple of that rate is decimated (:func:`resample_weld`:
    each new sample is a recorded one), which is what a recorder at that rate would have
    taken. Any other rate is refused (:func:`check_onto_rate`)."""
    name = weld.source or str(weld.metadata.get("weld_id", "the weld"))
    check_onto_rate(name, weld.sample_rate_hz, rate_hz, learnt)
    return resample_weld(weld, rate_hz)
