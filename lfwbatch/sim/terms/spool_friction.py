"""Viscous friction of the 3rd and 4th-stage spools, per valve.

Thesis 4.2.3 (footnote 3) ignores the spools' viscous friction: the sheet's
``third_stage.viscous_friction`` and ``fourth_stage.viscous_friction`` are 0. The oil film
in the spool's clearance drags on it with b * v [N], which slows the spool's fast moves: the
4th-stage spool lags its analog loop's demand more at the weld frequency and its harmonics,
so ``valve_a_spool_m``/``valve_b_spool_m`` lose amplitude and phase, and with them the flow
and the actuator pressures. The thesis equations already carry the coefficient (the spool
stage's b, eqs 14-17 and 24-27); the term names it as a candidate with its bounds (per
valve: ``fourth_stage.valve_b.viscous_friction``), and compiles nothing of its own.
"""

from __future__ import annotations

from lfwbatch.sim.terms.base import Param, Term

TERM = Term(
    id="spool-friction",
    description=(
        "viscous friction of the 3rd and 4th-stage valve spools: the oil film drags on "
        "each spool in proportion to its speed, so the spools lag their loops"
    ),
    sheet_entries=("third_stage.viscous_friction", "fourth_stage.viscous_friction"),
    params=(),
    states=(),
    outputs=(),
    n_params=0,
    block=lambda value: (),
    entries=(
        Param(
            "third_stage.viscous_friction",
            "N s/m",
            0.0,
            1e3,
            0.0,
            "viscous friction of the 3rd-stage spool",
        ),
        Param(
            "fourth_stage.viscous_friction",
            "N s/m",
            0.0,
            5e4,
            0.0,
            "viscous friction of the 4th-stage spool",
        ),
    ),
)
