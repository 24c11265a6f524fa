"""Turbulent cross-port bleed across the actuator piston: q = c * sqrt|P1 - P2| * sign.

Table 5 gives the actuator a laminar cross-piston leakage (a clearance flow in proportion
to P1 - P2, in the thesis equations) and a cross-port bleed of 0. A worn or damaged piston
seal, a bypass orifice or a leaking cross-port relief valve passes oil from the high to the
low chamber through a short restriction: an orifice, whose flow grows with the square root
of the pressure difference. It softens the actuator's hydraulic spring and costs pressure
difference at the force peaks, so the valves open wider for the same motion. The thesis
equations already carry this law (eq 33-36 with the sheet's ``actuator.cross_port_bleed``
[m^3/s/Pa^0.5], the root smoothed below ``fluid.orifice_regularisation_pressure``); the term
names it as a candidate and gives its bounds, and compiles nothing of its own.
"""

from __future__ import annotations

from lfwbatch.sim.terms.base import Param, Term

TERM = Term(
    id="actuator-leakage",
    description=(
        "turbulent cross-port bleed across the actuator piston: oil passes from the high "
        "to the low chamber through an orifice, q = c*sqrt|P1-P2| (a worn seal or a "
        "leaking bypass)"
    ),
    sheet_entries=("actuator.cross_port_bleed",),
    params=(),
    states=(),
    outputs=(),
    n_params=0,
    block=lambda value: (),
    entries=(
        Param(
            "actuator.cross_port_bleed",
            "m^3/s/Pa^0.5",
            0.0,
            2e-6,
            0.0,
            "orifice coefficient of the bleed (1e-7: 19 l/min at 100 bar)",
        ),
    ),
)
