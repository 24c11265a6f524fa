"""The valve wear trend (thesis 5.3): valve A wears faster than valve B.

High flows through the 4th-stage orifices wear the metering edges and open the clearances,
at uneven rates (thesis 5.3: "one valve could wear at a higher rate than the other"). A
wear state ``w`` (0 = new valves) maps onto the worn-valve parameters of FC2
(:data:`lfwbatch.synth.faults.FC2_WEAR`): valve A has ``RATE_A`` x, valve B ``RATE_B`` x
their underlap and flow-gain rise, so the A/B flow mismatch grows with ``w`` and the
load-control hold goes unstable once the combined wear is large enough.
"""

from __future__ import annotations

from lfwbatch.synth.faults import fc2_wear

RATE_A = 1.5
RATE_B = 0.5


def wear_values(component: str, w: float) -> dict[str, float]:
    """The ep entries (added to the machine's) of valves A and B at wear state ``w`` >= 0."""
    underlap, gain = fc2_wear(component)
    return {
        "lap_a": -underlap * RATE_A * w,
        "lap_b": -underlap * RATE_B * w,
        "flow_gain_a": gain * RATE_A * w,
        "flow_gain_b": gain * RATE_B * w,
    }
