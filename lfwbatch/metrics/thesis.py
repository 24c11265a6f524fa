"""The thesis's validation figures for the real LF60 (Table 6, Appendices 4 and 5).

These are the published results of the Simulink model against 17 recorded welds of the
real machine, kept beside our figures so that a report can say how our model on our
archive compares with the thesis's model on its machine. They are not targets computed
here. Mean NRMSE is a fraction; the AR/PD figures are shares of the 17 data sets outside
±10 % and ±36°. The acceleration row of Table 6 is garbled in the source: its NRMSE is
Appendix 4's (29 %), its AR/PD shares Appendix 5's ("both within the defined limits").
Maximum NRMSE is given where the text states it.
"""

from __future__ import annotations

from dataclasses import dataclass

#: How reports label these figures.
THESIS_LABEL = "thesis (real LF60)"
THESIS_SOURCE = "Williams, thesis Table 6 and Appendices 4–5: Simulink model vs 17 real LF60 welds"


@dataclass(frozen=True)
class ThesisFigures:
    """One signal's row: ``nrmse_mean`` and ``nrmse_max`` fractions, AR/PD shares of welds."""

    thesis_name: str
    nrmse_mean: float
    nrmse_max: float | None
    ar_out_of_limits: float | None
    pd_out_of_limits: float | None


#: Contract channel → the thesis's figures for it. Channels without a thesis figure
#: (``stroke_m``, ``valve_b_spool_m``, ``supply_pressure_pa``) are absent.
THESIS_TABLE6: dict[str, ThesisFigures] = {
    "position_m": ThesisFigures("In-plane displacement feedback", 0.07, 0.09, 0.00, 0.00),
    "force_n": ThesisFigures("In-plane force", 0.41, 0.49, 0.00, 0.00),
    "actuator_p1_pa": ThesisFigures("In-plane C1 pressure", 0.21, 0.24, 0.76, 0.35),
    "actuator_p2_pa": ThesisFigures("In-plane C2 pressure", 0.22, None, 0.88, 0.41),
    "resonator_load_n": ThesisFigures("Resonator load", 0.13, 0.17, 0.00, 0.18),
    "acceleration_m_s2": ThesisFigures("In-plane acceleration", 0.29, 0.41, 0.00, 0.00),
    "resonator_p1_pa": ThesisFigures("C1 resonator pressure", 0.08, 0.085, 0.35, 0.35),
    "resonator_p2_pa": ThesisFigures("C2 resonator pressure", 0.07, 0.08, 0.24, 0.35),
    "resonator_x1_m": ThesisFigures("C1 resonator position", 0.37, None, 0.29, 0.35),
    "resonator_x2_m": ThesisFigures("C2 resonator position", 0.40, None, 0.00, 0.06),
    "valve_a_spool_m": ThesisFigures("In-plane valve displacement", 0.18, None, 0.29, 0.18),
    "servo_drive": ThesisFigures("In-plane servo drive", 0.21, None, 0.06, 0.12),
}
