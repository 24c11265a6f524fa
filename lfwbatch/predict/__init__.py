"""Fault prediction (thesis 5.3, 6.4): the 4th-stage valve A/B flow difference per weld,
trended per machine from its healthy baseline, with a forecast of its limit crossing.

- :mod:`~lfwbatch.predict.flows`: the sub-model (eqs 28-31) and the per-weld flow difference;
- :mod:`~lfwbatch.predict.trend`: baseline, robust trend, CUSUM;
- :mod:`~lfwbatch.predict.forecast`: the growth model and the bootstrap forecast;
- :mod:`~lfwbatch.predict.machine`: one machine's limit, status and notification;
- :mod:`~lfwbatch.predict.service`, :mod:`~lfwbatch.predict.sheet`: the service log and the
  sheet's limit.

The batch over files is :mod:`lfwbatch.batch.predict`; the command ``lfwbatch predict``.
"""
