"""Calibration: fit the machine sheet's uncertain values to fault-free welds (issue 11).

One idea per module: :mod:`~lfwbatch.calibrate.parameters` (names, bounds, scaling),
:mod:`~lfwbatch.calibrate.residual` (the normalised residual vector),
:mod:`~lfwbatch.calibrate.evaluate` (the model at given values, the worker task),
:mod:`~lfwbatch.calibrate.fit` (the bounded least-squares driver),
:mod:`~lfwbatch.calibrate.identifiability` (what the welds can tell),
:mod:`~lfwbatch.calibrate.split` (held-out split and score),
:mod:`~lfwbatch.calibrate.sheet` (the calibrated sheet), :mod:`~lfwbatch.calibrate.report`
(the HTML page) and :mod:`~lfwbatch.calibrate.run` (the whole calibration).
"""

from lfwbatch.calibrate.run import CalibrateOptions, CalibrationResult, calibrate

__all__ = ["CalibrateOptions", "CalibrationResult", "calibrate"]
