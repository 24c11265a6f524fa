"""A running maximum over a sliding window, as ``scipy.ndimage.maximum_filter1d``."""

from __future__ import annotations

import numpy as np


def running_max(x: np.ndarray, width: int, before: int, fill: float | None = None) -> np.ndarray:
    """``out[k] = max(x[k - before : k - before + width])`` (same unit as ``x``).

    Samples beyond the ends are ``fill``, or the end sample itself when ``fill`` is None
    (scipy's ``mode="nearest"``); ``0 <= before < width``. O(n) for any width (van Herk / Gil-Werman: the maximum
    of a window is that of a block's suffix and the next block's prefix).
    """
    x = np.asarray(x, dtype=np.float64)
    after = width - 1 - before
    if x.size == 0 or width <= 1:
        return x.copy()
    if fill is None:
        padded = np.pad(x, (before, after), mode="edge")
    else:
        padded = np.pad(x, (before, after), constant_values=fill)
    blocks = -(-padded.size // width)
    tiles = np.full(blocks * width, -np.inf)
    tiles[: padded.size] = padded
    tiles = tiles.reshape(blocks, width)
    prefix = np.maximum.accumulate(tiles, axis=1).ravel()
    suffix = np.maximum.accumulate(tiles[:, ::-1], axis=1)[:, ::-1].ravel()
    start = np.arange(x.size)  # window k starts at padded[k]
    return np.maximum(suffix[start], prefix[start + width - 1])
