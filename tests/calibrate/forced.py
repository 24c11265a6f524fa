"""An identifiability assessment with one parameter's verdict forced, for round tests."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from lfwbatch.calibrate import run


def forcing(monkeypatch, name: str, change: Callable[[object, int], dict]) -> None:
    """Make every assessment of the fit rounds (those with held values' columns, not the
    one at the prior) call ``name`` not identifiable and apply ``change(assessment, i)``'s
    fields (i: its index)."""
    real = run.assess

    def forced(*args, **kwargs):
        a = real(*args, **kwargs)
        if not kwargs.get("fixed") or name not in a.names:  # at the prior: as it is
            return a
        i = a.names.index(name)
        ok = tuple(v and j != i for j, v in enumerate(a.identifiable))
        return dataclasses.replace(a, identifiable=ok, **change(a, i))

    monkeypatch.setattr(run, "assess", forced)
