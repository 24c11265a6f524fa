"""Boolean sample masks."""

from __future__ import annotations

import numpy as np


def widen(mask: np.ndarray, before: int, after: int) -> np.ndarray:
    """``mask`` [bool per sample] widened: True wherever a True sample lies at most
    ``before`` samples later or ``after`` samples earlier."""
    c = np.concatenate(([0], np.cumsum(mask)))
    i = np.arange(mask.size)
    return c[np.minimum(i + before + 1, mask.size)] - c[np.maximum(i - after, 0)] > 0
