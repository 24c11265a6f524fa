"""Phase-aligned time base: welds of different length on one grid."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lfwbatch.channels import PHASES
from lfwbatch.errors import LimitsError
from lfwbatch.limits import PhaseGrid

FS = 2048.0


def phases_with(burn_off_s: float) -> tuple[np.ndarray, dict[str, tuple[float, float]]]:
    durations = [0.5, 0.3, 1.2, burn_off_s, 0.2, 1.5]
    edges = np.concatenate([[0.0], np.cumsum(durations)])
    t = np.arange(0.0, edges[-1], 1 / FS)
    return t, {p: (float(edges[k]), float(edges[k + 1])) for k, p in enumerate(PHASES)}


def test_coordinate_maps_each_phase_onto_its_own_unit_interval():
    grid = PhaseGrid(64)
    t, phases = phases_with(1.2)
    u = grid.coordinate(t, phases)
    assert u[0] == 0.0
    assert np.all(np.diff(u) >= 0)
    k = PHASES.index("burn_off")
    start, end = phases["burn_off"]
    mid = (start + end) / 2
    assert grid.coordinate(np.array([mid]), phases)[0] == pytest.approx(k + 0.5, abs=1e-12)
    assert grid.time_of(np.array([k + 0.5]), phases)[0] == pytest.approx(mid, abs=1e-12)
    assert grid.phase_at(mid, phases) == "burn_off"
    assert grid.phase_at(-1.0, phases) == "contact"
    assert grid.phase_at(99.0, phases) == "forging"


def test_a_peak_at_the_same_phase_position_lands_in_the_same_bin_for_welds_of_different_length():
    grid = PhaseGrid(128)
    bins = []
    for burn_off in (0.96, 1.2, 1.44):  # +-20 %
        t, phases = phases_with(burn_off)
        start, end = phases["burn_off"]
        x = np.zeros(t.size)
        x[np.searchsorted(t, start + 0.3 * (end - start))] = 5.0
        a = grid.to_aligned(x, t, phases)
        assert a.max() == 5.0  # the peak is kept exactly (maximum within the bin)
        bins.append(int(np.argmax(a)))
    assert bins[0] == bins[1] == bins[2]
    assert bins[0] == PHASES.index("burn_off") * 128 + int(0.3 * 128)


def test_empty_bins_of_a_short_phase_are_interpolated():
    grid = PhaseGrid(512)  # ramp_down 0.2 s has 410 samples < 512 bins
    t, phases = phases_with(1.2)
    a = grid.to_aligned(t.copy(), t, phases)  # the signal is the time itself
    k = PHASES.index("ramp_down")
    seg = a[k * 512 : (k + 1) * 512]
    assert np.all(np.isfinite(seg))
    assert np.all(np.diff(seg) >= 0)
    start, end = phases["ramp_down"]
    assert seg[0] == pytest.approx(start, abs=1 / FS)
    assert seg[-1] == pytest.approx(end, abs=1 / FS)


@settings(max_examples=40, deadline=None)
@given(st.floats(0.8, 1.6), st.integers(4, 300), st.integers(0, 2**32 - 1))
def test_round_trip_never_lowers_a_welds_own_envelope(burn_off, points, seed):
    grid = PhaseGrid(points)
    t, phases = phases_with(burn_off)
    x = np.abs(np.random.default_rng(seed).standard_normal(t.size))
    back = grid.to_weld(grid.to_aligned(x, t, phases), t, phases)
    assert np.all(back >= x)  # exact by construction (max-of-neighbours edges)


@pytest.mark.parametrize("points", [4, 64, 256])
def test_to_weld_is_np_interp_between_the_max_of_neighbours_edges(points):
    grid = PhaseGrid(points)
    t, phases = phases_with(1.3)
    aligned = np.random.default_rng(points).random(grid.size)
    edges = np.r_[aligned[0], np.maximum(aligned[:-1], aligned[1:]), aligned[-1]]
    x = grid.coordinate(t, phases) * points
    expected = np.interp(x, np.arange(grid.size + 1.0), edges)
    np.testing.assert_array_equal(grid.to_weld(aligned, t, phases), expected)
    at = grid.position(t, phases)  # what detect computes once per weld
    np.testing.assert_array_equal(grid.to_weld(aligned, t, phases, at), expected)


def test_mapping_back_onto_a_longer_weld_interpolates_smoothly():
    grid = PhaseGrid(256)
    t1, p1 = phases_with(1.0)
    t2, p2 = phases_with(1.4)
    ramp = grid.coordinate(t1, p1)  # a signal linear in aligned time
    back = grid.to_weld(grid.to_aligned(ramp, t1, p1), t2, p2)
    # back on the other weld it follows that weld's aligned time to within two bins
    np.testing.assert_allclose(back, grid.coordinate(t2, p2), atol=2 / 256)


def test_bad_phase_boundaries_are_errors_that_name_the_problem():
    grid = PhaseGrid(8)
    t, phases = phases_with(1.2)
    with pytest.raises(LimitsError, match="missing \\['forging'\\]"):
        grid.boundaries({p: v for p, v in phases.items() if p != "forging"})
    with pytest.raises(LimitsError, match="unknown \\['welding'\\]"):
        grid.boundaries({**phases, "welding": (0.0, 1.0)})
    swapped = dict(phases, conditioning=(5.0, 6.0))
    with pytest.raises(LimitsError, match="in the order"):
        grid.boundaries(swapped)
    with pytest.raises(LimitsError, match="same length"):
        grid.to_aligned(np.zeros(3), t, phases)
    with pytest.raises(LimitsError, match="points"):
        grid.to_weld(np.zeros(5), t, phases)
    # the aggregate 'oscillation' phase may be passed along and is ignored
    assert grid.boundaries({**phases, "oscillation": (0.5, 3.4)}).shape == (7,)
