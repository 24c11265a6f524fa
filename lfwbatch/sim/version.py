"""The model's version: a hash of its equations (the sources of lfwbatch.sim).

Stored with every simulation result and limits database, so that results of another model
are never mixed with this one's (``lfwbatch limits rebuild`` after an upgrade).
"""

from __future__ import annotations

import hashlib
from functools import cache
from importlib import resources


@cache
def model_version() -> str:
    """sha256 over the model's source files, in name order (first 16 hex digits)."""
    digest = hashlib.sha256()
    folder = resources.files("lfwbatch.sim")
    for entry in sorted(folder.iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".py") and entry.name not in ("reference.py", "version.py"):
            digest.update(entry.name.encode())
            digest.update(entry.read_bytes())
    return digest.hexdigest()[:16]


def model_key(machine_sha256: str, substeps: int, measured_supply: bool) -> str:
    """Identity of a simulation result: model version, machine sheet and run options."""
    text = f"{model_version()}|{machine_sha256}|{substeps}|{int(measured_supply)}"
    return hashlib.sha256(text.encode()).hexdigest()[:16]
