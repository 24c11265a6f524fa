"""Keep freed memory in the heap (glibc), so that each weld's arrays reuse the last weld's.

A weld's chain allocates and frees tens of arrays of 0.2-14 MB (its signals, the model's
states at the controller's rate, the stacks of validation and diagnosis). glibc serves a
block above its mmap threshold (128 KiB at first, raised by frees up to 32 MiB) from
fresh pages and gives the heap's free top back to the kernel above its trim threshold, so
each weld touched fresh pages again: about 2,400 page faults per weld, 9-13 ms of kernel
time against 100-140 ms of user time (``/tmp`` loop of 40 welds through the nightly task,
one process, 2026-12-24). With the mmap threshold at its maximum and the trim threshold
at :data:`TRIM_THRESHOLD` a weld faults about 30 pages, and its user time falls too
(fresh pages are also cold in the cache): 8-10 % less CPU per weld. The price is that a
worker keeps its peak heap until it exits, which it does at the end of the batch.

:func:`keep_freed_memory` sets this for the calling process (``mallopt``) and, through
glibc's environment variables (read when a process starts), for the worker processes it
starts; a threshold the user has set in the environment (its variable, or
``GLIBC_TUNABLES``) is left alone. Elsewhere than glibc it does nothing.
"""

from __future__ import annotations

import ctypes
import os
import sys

#: Blocks below this [B] come from the heap: glibc's largest mmap threshold on 64-bit.
MMAP_THRESHOLD = 32 << 20
#: The heap's free top above this [B] goes back to the kernel.
TRIM_THRESHOLD = 256 << 20
#: mallopt(3) parameters, the environment variables glibc reads them from, and their
#: names in ``GLIBC_TUNABLES``.
_SETTINGS = (
    (-3, "MALLOC_MMAP_THRESHOLD_", "glibc.malloc.mmap_threshold", MMAP_THRESHOLD),
    (-1, "MALLOC_TRIM_THRESHOLD_", "glibc.malloc.trim_threshold", TRIM_THRESHOLD),
)


def keep_freed_memory() -> None:
    """Raise glibc's mmap and trim thresholds for this process and the processes it starts
    (see the module); a no-op off Linux, off glibc (no ``mallopt``), or for a threshold the
    user set (its environment variable, or ``GLIBC_TUNABLES``)."""
    if not sys.platform.startswith("linux"):
        return
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):  # not glibc
        return
    tunables = os.environ.get("GLIBC_TUNABLES", "")
    for param, name, tunable, value in _SETTINGS:
        if name in os.environ or f"{tunable}=" in tunables:
            continue
        if mallopt(param, value) == 1:  # 1: glibc took it
            os.environ[name] = str(value)
