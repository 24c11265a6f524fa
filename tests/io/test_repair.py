"""NaN-run repair and resampling, checked against scalar loops and exact linear signals."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lfwbatch.errors import RecordingError
from lfwbatch.io.repair import (
    fill_gaps,
    max_run_samples,
    onto_rate,
    repair_channels,
    resample,
    runs,
    uniform_grid,
    whole_multiple,
)
from lfwbatch.io.weld import Weld


def _runs_loop(mask):
    out, start = [], None
    for i, m in enumerate(mask):
        if m and start is None:
            start = i
        if not m and start is not None:
            out.append((start, i - start))
            start = None
    if start is not None:
        out.append((start, len(mask) - start))
    return out


@given(st.lists(st.booleans(), max_size=60))
def test_runs_match_a_scalar_loop(mask):
    starts, lengths = runs(np.array(mask, dtype=bool))
    assert list(zip(starts.tolist(), lengths.tolist(), strict=True)) == _runs_loop(mask)


def test_fill_gaps_interpolates_short_interior_runs_exactly():
    x = np.linspace(0.0, 10.0, 101)
    y = x.copy()
    y[0] = np.nan  # edge: stays
    y[10:13] = np.nan  # 3 samples: filled
    y[40:50] = np.nan  # 10 samples: too long for max 5
    y[-2:] = np.nan  # edge: stays
    out, filled = fill_gaps(y, max_samples=5)
    assert filled == 3
    np.testing.assert_allclose(out[10:13], x[10:13], rtol=0, atol=1e-12)  # linear: exact
    assert np.isnan(out[0]) and np.isnan(out[40:50]).all() and np.isnan(out[-2:]).all()
    assert np.isnan(y[10:13]).all()  # the input is not modified


def test_a_held_state_takes_its_one_neighbour_at_either_end():
    """The control mode lost at the first samples starts in the mode of its first recorded
    sample, and lost at the last ones stays in the last (a state, unlike a signal, is
    known from one side); longer runs and an all-lost column stay NaN."""
    mode = np.r_[[np.nan] * 3, [0.0] * 5, [1.0] * 5, [np.nan] * 2]
    out, filled = fill_gaps(mode, max_samples=3, how="hold")
    np.testing.assert_array_equal(out, np.r_[[0.0] * 8, [1.0] * 7])
    assert filled == 5
    out, filled = fill_gaps(mode, max_samples=2, how="hold")  # the leading 3 are too many
    assert filled == 2 and np.isnan(out[:3]).all() and (out[-2:] == 1.0).all()
    out, filled = fill_gaps(np.full(4, np.nan), max_samples=9, how="hold")
    assert filled == 0 and np.isnan(out).all()


def test_repair_limit_in_seconds():
    assert max_run_samples(0.02, 2048.0) == 40  # 40 / 2048 = 19.5 ms <= 20 ms
    assert max_run_samples(0.02, 1000.0) == 20
    channels = {
        "forge_force_n": np.r_[1.0, [np.nan] * 40, 2.0],
        "command_position_m": np.r_[[1.0] * 9, [np.nan] * 41, [2.0] * 9],
    }
    out, filled, mask = repair_channels(channels, 0.02, 2048.0)
    assert mask.sum() == 40 and mask[1:41].all()
    assert filled == 40 and not np.isnan(out["forge_force_n"]).any()
    assert np.isnan(out["command_position_m"]).sum() == 41


def test_only_the_model_inputs_are_filled_the_command_by_a_cubic():
    """A lost sample of a measured output stays lost (never compared); across 4.9 ms of a
    50 Hz sine at this gap's phase the cubic fill of the command is within 0.5 % of the
    amplitude where a straight line is 4.7 % off (at the worst phase, 2.4 % and 33 %)."""
    t = np.arange(0.0, 0.2, 1 / 2048)
    sine = np.sin(2 * np.pi * 50 * t)
    gap = slice(200, 210)  # 10 samples, 4.9 ms
    lost = sine.copy()
    lost[gap] = np.nan
    out, filled, _ = repair_channels(
        {"command_position_m": lost, "forge_force_n": lost, "position_m": lost}, 0.02, 2048.0
    )
    assert filled == 20 and np.isnan(out["position_m"][gap]).all()
    assert np.abs(out["command_position_m"] - sine).max() < 5e-3
    assert np.abs(out["forge_force_n"] - sine).max() > 0.04  # linear: fine for a slow force


def test_uniform_grid_includes_the_end():
    grid = uniform_grid(1.0, 4.0)
    np.testing.assert_array_equal(grid, [0.0, 0.25, 0.5, 0.75, 1.0])


def test_resample_linear_signal_and_states():
    rng = np.random.default_rng(0)
    t = np.sort(np.r_[0.0, rng.uniform(0.0, 1.0, 300), 1.0])
    t = np.unique(t)
    line = 3.0 * t - 1.0
    mode = (t >= 0.5).astype(float)
    grid, out = resample(t, {"position_m": line, "control_mode": mode}, 1000.0)
    np.testing.assert_allclose(np.diff(grid), 1e-3, rtol=0, atol=1e-12)  # [s]
    np.testing.assert_allclose(out["position_m"], 3.0 * grid - 1.0, rtol=0, atol=1e-12)
    assert set(np.unique(out["control_mode"])) <= {0.0, 1.0}
    # held, not interpolated: switches at the first grid point at or after the first t >= 0.5
    switch = t[np.argmax(mode)]
    assert grid[np.argmax(out["control_mode"])] >= switch - 1e-12


def test_resample_keeps_nan_local():
    t = np.arange(11) / 10.0
    x = np.arange(11.0)
    x[5] = np.nan
    grid, out = resample(t, {"force_n": x}, 20.0)
    nan_at = grid[np.isnan(out["force_n"])]
    np.testing.assert_allclose(nan_at, [0.45, 0.5, 0.55], rtol=0, atol=1e-12)  # only around t=0.5


def test_decimation_keeps_recorded_samples_and_other_rates_are_refused():
    t = np.arange(4000) / 6144.0
    weld = Weld(t, {"position_m": np.sin(2 * np.pi * 50 * t)}, {}, 6144.0)
    down = onto_rate(weld, 2048.0, "the limits")
    np.testing.assert_array_equal(down["position_m"], weld["position_m"][::3])
    assert whole_multiple(6144.0, 2048.0) and whole_multiple(4096.0 * 1.0005, 2048.0)
    assert not whole_multiple(10_000.0, 2048.0) and not whole_multiple(3000.0, 2048.0)
    t10 = np.arange(4000) / 10_000.0
    odd = Weld(t10, {"position_m": np.sin(2 * np.pi * 50 * t10)}, {"weld_id": "W"}, 10_000.0)
    with pytest.raises(RecordingError, match="not a whole multiple of the 2048 Hz"):
        onto_rate(odd, 2048.0, "the limits")
