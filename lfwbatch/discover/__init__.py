"""Missing-physics discovery: locate where model and recordings differ, name the physics
left out (or say that none known explains it), model it and show the fit improve.

    result = discover(paths, "out", DiscoverOptions(jobs=2))
    result.to_json()["findings"]           # best first; out/machine.toml holds the fit

See :mod:`lfwbatch.discover.run` for the steps, :mod:`lfwbatch.discover.library` for the
candidate physics.
"""

from lfwbatch.discover.run import DiscoverOptions, DiscoveryResult, Finding, discover

__all__ = ["DiscoverOptions", "DiscoveryResult", "Finding", "discover"]
