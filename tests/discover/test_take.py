"""Which accepted fit a round takes into the model (constructed scans and fits, no runs)."""

from __future__ import annotations

import numpy as np

from lfwbatch.discover.accept import Verdict
from lfwbatch.discover.explain import Fit, Scan
from lfwbatch.discover.library import candidate
from lfwbatch.discover.run import _bootstrap, _contenders, _take

FRICTION = candidate("resonator-piston-friction")
SUPPLY = candidate("supply-pressure-drop")
BASE = np.array([1.0, 1.1, 0.9, 1.0, 1.05])
ACCEPTED = Verdict(True, 0.3, 5.0, -100.0, 0.7, "accepted")
REFUSED = Verdict(False, 0.3, 5.0, -100.0, 0.26, "explains 26 % of the located mismatch only")


def _scan(c, share: float) -> Scan:
    """A scan whose one grid value removes ``share`` of every weld's objective."""
    return Scan(c, (1.0,), (1.0 - share) * BASE[None, :], BASE)


def _tried(c, sse_after: float):
    return (Fit(c, (1.0,), ((0.9, 1.1),), 5.0, sse_after, 30000, 5), ACCEPTED, None)


def test_an_accepted_fit_the_resamples_never_choose_stays_out_of_the_model():
    """The moved plant: a term standing in for sheet values off beyond the calibration
    step passes the held-out tests though every resample's scan prefers another one."""
    scans = [_scan(SUPPLY, 0.4), _scan(FRICTION, 0.2)]
    best, shaky = _take([_tried(FRICTION, 2.0)], scans, _bootstrap(len(BASE), 0))
    assert best is None
    assert shaky[0].candidate is FRICTION


def test_the_best_accepted_fit_the_resamples_choose_is_taken():
    scans = [_scan(SUPPLY, 0.4), _scan(FRICTION, 0.2)]
    tried = [_tried(FRICTION, 1.0), _tried(SUPPLY, 2.0)]
    best, shaky = _take(tried, scans, _bootstrap(len(BASE), 0))
    assert best[0].candidate is SUPPLY
    assert shaky is None


def test_a_candidate_the_held_out_welds_refused_takes_no_resample_from_an_accepted_one():
    """Two effects in one plant: the scan prefers one whose fit the held-out welds refuse
    (it explains too little of the located mismatch); a refit on a resample would fit and
    refuse it again, so the accepted one is chosen in every resample."""
    scans = [_scan(SUPPLY, 0.4), _scan(FRICTION, 0.2)]
    tried = [(_tried(SUPPLY, 3.0)[0], REFUSED, None), _tried(FRICTION, 2.0)]
    counts = _bootstrap(len(BASE), 0)
    rivals = _contenders(scans, tried)
    assert [s.candidate for s in rivals] == [FRICTION]
    best, shaky = _take(tried, rivals, counts)
    assert best[0].candidate is FRICTION and shaky is None
    best, shaky = _take(tried, scans, counts)  # counted against the refused one: uncertain
    assert best is None and shaky[0].candidate is FRICTION
