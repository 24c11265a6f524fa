"""The transducers' own calibration taken out of the residual (lfwbatch.calibrate.transducers)."""

from __future__ import annotations

import numpy as np

from lfwbatch.calibrate.transducers import GAIN_LIMIT, TransducerColumns, without_calibration


def _weld(model: dict[str, np.ndarray], recorded: dict[str, np.ndarray], machine: str, calibrated):
    """(residual, columns) laid out as lfwbatch.calibrate.residual.weld_residual lays them out,
    with a made-up per-sample normalisation factor."""
    residual, cols, spans, start = [], [], [], 0
    for s, m in model.items():
        f = np.full(len(m), 1.0 / (np.std(recorded[s]) * np.sqrt(len(m))))
        residual.append((recorded[s] - m) * f)
        on = s in calibrated
        cols.append(np.vstack([m * f, f]) if on else np.zeros((2, len(m))))
        if on:
            spans.append((s, start, start + len(m)))
        start += len(m)
    return np.concatenate(residual), TransducerColumns(np.hstack(cols), tuple(spans), machine)


def _signals(rng, n=400):
    t = np.arange(n) / 256.0
    return {
        "p": 1e6 + 2e5 * np.sin(2 * np.pi * 50 * t + rng.uniform(0, 6)),
        "x": 1e-3 * np.sin(2 * np.pi * 50 * t + rng.uniform(0, 6)),
    }


def test_a_recording_that_is_gain_and_zero_of_the_model_leaves_nothing():
    rng = np.random.default_rng(1)
    welds = []
    for _ in range(3):  # one machine: one gain and zero for all its welds
        m = _signals(rng)
        rec = {"p": (1 + 0.004) * m["p"] - 3000.0, "x": m["x"]}
        welds.append(_weld(m, rec, "LF60-1", {"p"}))
    before = [r for r, _ in welds]
    after = without_calibration(before, [c for _, c in welds])
    for r0, r1 in zip(before, after, strict=True):
        assert np.linalg.norm(r0) > 1e-3
        assert np.linalg.norm(r1) < 1e-9 * np.linalg.norm(r0)


def test_machines_are_calibrated_apart_and_other_channels_stay():
    rng = np.random.default_rng(2)
    welds = []
    for machine, gain in (("LF60-1", 0.003), ("LF60-2", -0.005)):
        m = _signals(rng)
        rec = {"p": (1 + gain) * m["p"], "x": 1.01 * m["x"]}  # x is not a calibrated channel
        welds.append(_weld(m, rec, machine, {"p"}))
    after = without_calibration([r for r, _ in welds], [c for _, c in welds])
    for (r0, _), r1 in zip(welds, after, strict=True):
        n = len(r0) // 2
        assert np.max(np.abs(r1[:n])) < 1e-9 * np.max(np.abs(r0[:n]))  # p: gain removed
        np.testing.assert_array_equal(r1[n:], r0[n:])  # x: untouched


def test_a_gain_beyond_the_limit_stays_in_the_residual():
    rng = np.random.default_rng(3)
    m = _signals(rng)
    gain = 3 * GAIN_LIMIT  # a wrong parameter, not a transducer
    r, cols = _weld(m, {"p": (1 + gain) * m["p"], "x": m["x"]}, "LF60-1", {"p"})
    (after,) = without_calibration([r], [cols])
    n = len(r) // 2
    f = cols.columns[1, :n]
    zero = (r[:n] - after[:n]) / f - GAIN_LIMIT * m["p"]  # removed: the limit's gain + a zero
    np.testing.assert_allclose(zero, zero[0], rtol=0, atol=1e-6 * np.max(np.abs(m["p"])))
    assert np.linalg.norm(after[:n]) > 0.5 * (gain - GAIN_LIMIT) / gain * np.linalg.norm(
        r[:n] - np.mean(r[:n])
    )
