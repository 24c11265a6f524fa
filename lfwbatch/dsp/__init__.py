"""Signal-processing kernels the diagnosis path needs, without importing scipy.

Importing ``scipy.signal``, ``scipy.ndimage`` and ``scipy.interpolate`` costs a fresh
``lfwbatch diagnose`` 2-4 s on this machine, more than the diagnosis itself. The few
functions used are written here in numpy (:mod:`~lfwbatch.dsp.running`) and numba
(:mod:`~lfwbatch.dsp.filters`, :mod:`~lfwbatch.dsp.spline`) and tested against scipy's
(tests/test_dsp.py).
"""
