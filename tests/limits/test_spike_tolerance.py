"""Spike limits from few welds: the tolerance bound (lfwbatch.limits.tolerance).

The defect this guards against: with limits from 10 fault-free welds, 2.3 % of other
fault-free welds of the synthetic plant got a spike fault at transients whose size differs
from weld to weld (the servo drive's step where the command reaches zero) or whose time
jitters (where the oscillation stops). Here the residuals carry both kinds of transient.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json

import numpy as np
import pytest

from lfwbatch.channels import PHASES
from lfwbatch.errors import LimitsError
from lfwbatch.limits import LimitSettings, WeldResiduals, open_limits
from lfwbatch.limits.detect import detect_signal
from lfwbatch.limits.tolerance import independent_tests, tolerance_bound, tolerance_factor

from .synthetic import learnt_limits

FS = 2048.0
NOISE = 0.005  # white noise of the residual [signal unit]
SIGNAL = "servo_drive"


def transient_weld(rng, index: int, spike_at: str | None = None, spike: float = 0.0):
    """A fault-free residual with two transients of the plant's kinds, and optionally a
    3 ms spike of height ``spike`` at 60 % of phase ``spike_at``; returns (weld, spike time)."""
    burn_off = rng.uniform(0.8, 1.2)
    edges = np.concatenate([[0.0], np.cumsum([0.3, 0.2, 0.8, burn_off, 0.2, 0.8])])
    t = np.arange(0.0, edges[-1], 1 / FS)
    phases = {p: (float(edges[k]), float(edges[k + 1])) for k, p in enumerate(PHASES)}
    r = NOISE * rng.standard_normal(t.size)
    # a step where the command reaches zero (the start of forging), of a size that differs
    # from weld to weld (model and plant step by different amounts), 0-2 samples late
    switch = np.searchsorted(t, phases["forging"][0]) + rng.integers(0, 3)
    r[switch:] += rng.normal(0.0, 0.05)
    # a short burst where the oscillation stops, at a time that jitters by +-15 ms
    at = phases["ramp_down"][0] + 0.03 + rng.uniform(-0.015, 0.015)
    burst = (t >= at) & (t < at + 0.004)
    r[burst] += rng.lognormal(np.log(0.03), 0.5) * np.sin(2 * np.pi * 500 * (t[burst] - at))
    spike_s = None
    if spike_at:
        start, end = phases[spike_at]
        spike_s = start + 0.6 * (end - start)
        i0 = np.searchsorted(t, spike_s)
        r[i0 : i0 + 6] += spike
    sha = hashlib.sha256(r.tobytes()).hexdigest()
    return WeldResiduals(f"T{index}", "blisk-a", sha, t, {SIGNAL: r}, phases), spike_s


@pytest.fixture(scope="module")
def ten_weld_limits(tmp_path_factory):
    rng = np.random.default_rng(2026)
    welds = [transient_weld(rng, i)[0] for i in range(10)]
    return learnt_limits(tmp_path_factory.mktemp("tolerance") / "db", welds)


def spike_faults(limits, welds) -> int:
    return sum(
        detect_signal(
            SIGNAL, w.residuals[SIGNAL], w.time_s, w.phases, limits, limits.settings
        ).spike_detected
        for w in welds
    )


def test_limits_from_ten_welds_give_fault_free_welds_no_spike_fault(ten_weld_limits):
    rng = np.random.default_rng(77)
    held_out = [transient_weld(rng, 1000 + i)[0] for i in range(200)]
    # the thesis's limit alone (spike margin x maximum of the 10 welds) trips on some:
    # the defect is reproduced by these residuals
    bare = dataclasses.replace(ten_weld_limits, spike_floor={})
    assert spike_faults(bare, held_out) >= 3  # 1.5 % or more (4 of 200 when written)
    # with the tolerance bound: at most the 1 % the settings allow (0 of 200 when written)
    assert spike_faults(ten_weld_limits, held_out) <= 2


@pytest.mark.parametrize("phase", ["ramp_up", "burn_off", "ramp_down"])
def test_a_real_spike_still_trips(ten_weld_limits, phase):
    """A 3 ms spike of 20 noise sigmas (the size the docs' spike test uses) during
    oscillation, ramp down included (away from its transients), is still found."""
    rng = np.random.default_rng(5)
    for k in range(3):
        weld, at = transient_weld(rng, 500 + k, spike_at=phase, spike=20 * NOISE)
        d = detect_signal(
            SIGNAL, weld.residuals[SIGNAL], weld.time_s, weld.phases, ten_weld_limits,
            ten_weld_limits.settings,
        )  # fmt: skip
        assert d.spike_detected and d.first_trip_s == pytest.approx(at, abs=0.004)


def test_the_bound_never_lowers_the_thesis_limit_and_covers_what_few_welds_miss():
    rng = np.random.default_rng(1)
    welds = rng.lognormal(0.0, 0.5, size=(10, 64))
    bound = tolerance_bound(welds, 100, 0.01, 0.9, jitter_points=0)
    # p = 1 - 1e-4, n = 10, gamma = 0.9: k from the noncentral t
    k = tolerance_factor(10, 1 - 1e-4, 0.9)
    logs = np.log(welds)
    expected = np.exp(logs.mean(axis=0) + k * logs.std(axis=0, ddof=1))
    np.testing.assert_allclose(bound, expected, rtol=1e-12)
    assert k == pytest.approx(5.5385, abs=1e-4)  # tables of one-sided tolerance factors
    from scipy.special import nctdtrit
    from scipy.stats import norm

    for n in (3, 8, 10, 20, 100, 5000):
        for coverage in (0.99, 1 - 1e-4, 1 - 7.3e-6):
            for confidence in (0.5, 0.9, 0.99):
                nc = norm.ppf(coverage) * np.sqrt(n)
                exact = nctdtrit(n - 1, nc, confidence) / np.sqrt(n)
                assert tolerance_factor(n, coverage, confidence) == pytest.approx(exact, rel=1e-10)
    # the factor shrinks as welds are added, towards the normal quantile z_p = 3.72
    assert tolerance_factor(10, 1 - 1e-4, 0.9) > tolerance_factor(20, 1 - 1e-4, 0.9) > 3.72
    # a weld's transient a few points from the others' is compared with theirs
    shifted = np.zeros((5, 40))
    for i in range(5):
        shifted[i, 20 + i] = 1.0
    shifted += 1e-3
    bound = tolerance_bound(shifted, 1, 0.01, 0.9, jitter_points=4)
    assert bound[20:25].min() > 1.0
    assert independent_tests(15, 1536, 8) == 15 * 91
    with pytest.raises(LimitsError, match="n >= 2"):
        tolerance_factor(1, 0.9, 0.9)


def test_settings_refuse_a_false_alarm_rate_outside_0_1():
    with pytest.raises(LimitsError, match="spike_false_alarm"):
        LimitSettings(spike_false_alarm=0.0)
    with pytest.raises(LimitsError, match="spike_jitter_points"):
        LimitSettings(spike_jitter_points=-1)


def test_a_database_written_before_the_bound_loads_with_it(tmp_path):
    """Manifests without the three settings (older lfwbatch) take the defaults, and the
    bound comes from the stored envelopes: no rebuild needed."""
    rng = np.random.default_rng(3)
    path = tmp_path / "db"
    new = learnt_limits(path, [transient_weld(rng, i)[0] for i in range(8)])
    manifest = json.loads((path / "manifest.json").read_text())
    for key in ("spike_false_alarm", "spike_confidence", "spike_jitter_points"):
        del manifest["components"]["blisk-a"]["settings"][key]
    (path / "manifest.json").write_text(json.dumps(manifest))
    old = open_limits(path).component_limits("blisk-a")
    assert old.settings == new.settings
    np.testing.assert_array_equal(old.spike_floor[SIGNAL], new.spike_floor[SIGNAL])
