"""The valve wear trend (thesis 5.3): valve A wears faster than valve B.

High flows through the 4th-stage orifices wear the metering edges and open the clearances,
at uneven rates (thesis 5.3: "one valve could wear at a higher rate than the other"). A
wear state ``w`` (0 = new valves) sets, per valve (valve A ``RATE_A`` x ``w``, valve B
``RATE_B`` x ``w``):

- FC2's worn-valve underlap and flow-gain rise (:data:`lfwbatch.synth.faults.FC2_WEAR`):
  the A/B flow mismatch grows and the load-control hold goes unstable once the combined
  wear is large enough;
- a steady axial flow force on the valve's 4th-stage spool, ``FLOW_FORCE_N_PA`` at
  ``w = 1`` [N/Pa at full opening] (Table 4's "max flow force per land", zero for new
  valves): eroded, rounded metering edges turn the jet towards the spool axis, so its
  axial reaction on the spool grows. It is what makes a worn valve's spool move unlike
  its twin's (it lags and undershoots the common drive), the only way per-valve wear can
  show in the recorded spool positions: the lap and flow gain act downstream of the spool
  loop, which holds both spools at the same position whatever they pass.

:func:`wear_schedule` spreads the wear over a trend: wear accelerates (larger clearances
pass more flow, which erodes faster), ``w`` rising as ``(exp(g u) - 1) / (exp(g) - 1)`` of
the trend's fraction ``u`` with ``g`` = :data:`ACCELERATION`.
"""

from __future__ import annotations

import math

from lfwbatch.synth.faults import fc2_wear

RATE_A = 1.5
RATE_B = 0.5
#: Flow force of worn edges at wear state 1 [N/Pa at full opening]: about 1 kN per 100 bar
#: of land pressure drops on valve A at the end of a trend (the flow-force effect of
#: lfwbatch.synth.effects is 4e-4 N/Pa on both valves).
FLOW_FORCE_N_PA = 1.0e-4
#: Growth exponent of the wear over a trend [1] (0 would be linear).
ACCELERATION = 1.5


def wear_values(component: str, w: float) -> dict[str, float]:
    """The ep entries (added to the machine's) of valves A and B at wear state ``w`` >= 0."""
    underlap, gain = fc2_wear(component)
    return {
        "lap_a": -underlap * RATE_A * w,
        "lap_b": -underlap * RATE_B * w,
        "flow_gain_a": gain * RATE_A * w,
        "flow_gain_b": gain * RATE_B * w,
        "flow_force_wear_a_n_pa": FLOW_FORCE_N_PA * RATE_A * w,
        "flow_force_wear_b_n_pa": FLOW_FORCE_N_PA * RATE_B * w,
    }


def wear_schedule(u: float, end: float) -> float:
    """Wear state at fraction ``u`` in [0, 1] of a trend that ends at ``end`` (accelerating)."""
    g = ACCELERATION
    return end * (math.exp(g * u) - 1.0) / (math.exp(g) - 1.0) if g > 0 else end * u
