"""The discrete phases of walking: one type for the gait, the controllers and the simulator.

A :class:`Phase` is a string enum, so ``phase == "ssp"`` and ``{"ssp": ...}[phase]``
work as with plain strings. The transitions between phases are
:mod:`bipedctl.hybrid.phase_table`.
"""

from __future__ import annotations

from enum import StrEnum


class Phase(StrEnum):
    """Discrete phase of the hybrid state."""

    SSP = "ssp"  #: single support: one foot on the ground
    DSP = "dsp"  #: double support: both feet on the ground
    FALLEN = "fallen"  #: terminal: the run fell
