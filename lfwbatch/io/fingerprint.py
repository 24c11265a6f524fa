"""Content hash of a weld: the same samples and metadata give the same hash, whatever the
file format or name (used to reuse simulation results and to count a weld once in limits)."""

from __future__ import annotations

import hashlib
import json

import numpy as np

from lfwbatch.io.weld import Weld


def content_hash(weld: Weld) -> str:
    """sha256 (first 16 hex digits) of time, channels (by name) and metadata."""
    digest = hashlib.sha256()
    digest.update(np.ascontiguousarray(weld.time_s, dtype=np.float64).tobytes())
    for name in sorted(weld.channels):
        digest.update(name.encode())
        digest.update(np.ascontiguousarray(weld.channels[name], dtype=np.float64).tobytes())
    digest.update(json.dumps(weld.metadata, sort_keys=True, default=str).encode())
    digest.update("|".join(weld.processing).encode())
    return digest.hexdigest()[:16]
