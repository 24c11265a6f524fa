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
    """sha256 over the model's source files (lfwbatch.sim and its physics terms), in name
    order (first 16 hex digits). A model's own identity is :attr:`lfwbatch.sim.value.Model.key`."""
    digest = hashlib.sha256()
    for package in ("lfwbatch.sim", "lfwbatch.sim.terms"):
        folder = resources.files(package)
        for entry in sorted(folder.iterdir(), key=lambda e: e.name):
            if entry.name.endswith(".py") and entry.name not in ("reference.py", "version.py"):
                digest.update(f"{package}.{entry.name}".encode())
                digest.update(entry.read_bytes())
    return digest.hexdigest()[:16]
