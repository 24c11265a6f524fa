"""The in-plane model (thesis chapter 4); importing it sets up numba's cache folder."""

from lfwbatch.sim import numba_cache

numba_cache.configure()
