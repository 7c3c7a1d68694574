"""Phases of the walking hybrid system and its transitions, defined once as data.

::

     held feet (ideal):   swing-foot height ↓ 0, localised in the plant step, or
                          the SSP reference ended with the swing foot within
                          tolerance (fallback)
     sensed (frictional,  swing-foot normal force ↑ threshold, sensed at a control
     mujoco):             sample (past the SSP reference the foot keeps descending)
     ┌─────┐   reset: touchdown (held: plastic double impact)    ┌─────┐
     │ SSP │ ──────────────────────────────────────────────────► │ DSP │
     └─────┘ ◄────────────────────────────────────────────────── └─────┘
        │        DSP time remaining ↓ 0 (timed, exact), or          │
        │        sensed: the rear foot's load ↓ threshold (lift-off) │
        │        reset: swap legs (held: the rear foot is let go)   │
        └──────────────────────┬────────────────────────────────────┘
                               │ hip height or torso pitch out of bounds, non-finite
                               │ state, or no touchdown within the late limit
                               ▼
                           ┌────────┐
                           │ FALLEN │  (terminal: outcome "fell", with the reason)
                           └────────┘

A run that reaches its time limit first ends "truncated"; one that walks its
steps ends "walked" (:class:`Outcome`).

A guard is a signed scalar of the state; its transition fires when it reaches
zero from above (guard ≤ 0), and the simulator enters the transition's target
phase and applies its reset. How the simulator watches a guard is its ``kind``:

* ``state``: evaluated after every plant step and localised inside the step by
  bisection (the ideal plant's touchdown, where the impact time matters);
* ``timed``: a known instant, hit exactly by splitting the plant step;
* ``sampled``: read at control samples, as a robot's sensors would be (a sensed
  plant's touchdown from the foot's normal force: the impact itself already
  happened inside the contact model);
* ``step``: checked at the end of every plant step (falls).

Which edges a run uses depends on its plant only through
:attr:`~bipedctl.plant.Plant.holds_feet`: ``"held"`` edges for a plant whose feet
the phase machine holds (ideal), ``"sensed"`` edges for one whose contact model
decides (frictional, mujoco). :data:`TRANSITIONS` is what
:class:`~bipedctl.hybrid.phase_machine.PhaseMachine` runs: it evaluates the guards
of the edges leaving the current phase by name, and applies the named reset.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import Literal

from bipedctl.model.phase import Phase

GuardKind = Literal["state", "timed", "sampled", "step"]
#: How a plant's contacts come about: held by the phase machine, or sensed.
ContactKind = Literal["held", "sensed"]
BOTH: tuple[ContactKind, ...] = ("held", "sensed")


class Outcome(StrEnum):
    """How a run ended."""

    WALKED = "walked"  #: every requested step completed
    FELL = "fell"  #: the FALLEN phase was entered (the reason is logged)
    TRUNCATED = "truncated"  #: the time limit came first, without a fall
    CONTROLLER_FAILED = "controller failed"  #: the controller raised or returned a bad Tθ
    INTERRUPTED = "interrupted"  #: stopped by Ctrl-C (KeyboardInterrupt)


@dataclass(frozen=True)
class Transition:
    """One edge of the phase machine.

    Attributes:
        source: Phase it leaves (None: any phase, for falls).
        target: Phase it enters.
        guard: Name of the signed scalar that triggers it.
        kind: How the guard is watched (module docstring).
        reset: Name of the reset map applied to the state.
        contacts: The kinds of plant that use this edge ("held", "sensed").
        description: One line for docs and logs.
    """

    source: Phase | None
    target: Phase
    guard: str
    kind: GuardKind
    reset: str
    contacts: tuple[ContactKind, ...]
    description: str


TRANSITIONS: tuple[Transition, ...] = (
    Transition(
        Phase.SSP, Phase.DSP, "swing_foot_height_m", "state", "touchdown", ("held",),
        "touchdown: the armed swing foot reaches the ground, localised in the plant step; "
        "reset: plastic double impact, both feet held (with simulation.double_support = "
        "'none': the landing foot's impact alone and the legs swap at once, no DSP)",
    ),
    Transition(
        Phase.SSP, Phase.DSP, "swing_foot_force_margin_N", "sampled", "touchdown",
        ("sensed",),
        "touchdown: the armed swing foot's normal force rises above the threshold "
        "(touchdown_force_fraction of the robot's weight), sensed at a control sample; "
        "reset: none on the state (the contact model made the impact), DSP reference from "
        "where the foot is (with simulation.double_support = 'none': the legs swap at once)",
    ),
    Transition(
        Phase.SSP, Phase.DSP, "late_foot_height_margin_m", "sampled", "touchdown",
        ("held",),
        "touchdown fallback: the SSP reference has ended and the armed swing foot is within "
        "touchdown_tolerance_m of the ground (on the frictional plant the foot instead keeps "
        "descending until it feels the ground)",
    ),
    Transition(
        Phase.DSP, Phase.SSP, "dsp_time_remaining_s", "timed", "swap", BOTH,
        "end of the DSP reference: the legs swap roles (ideal: the rear foot is let go; "
        "frictional: it lifts when the contact model lets it)",
    ),
    Transition(
        Phase.DSP, Phase.SSP, "rear_foot_force_margin_N", "sampled", "swap", ("sensed",),
        "early lift-off: the rear foot's sensed normal force stays below the threshold over "
        "the sensing time (touchdown_debounce_s); reset: the legs swap, single support on the "
        "front foot, its reference blended from the measured state over handover_blend_s",
    ),
    Transition(
        Phase.SSP, Phase.FALLEN, "touchdown_overrun_margin_s", "sampled", "fall", BOTH,
        "no touchdown within late_touchdown_limit_s after the SSP reference ended",
    ),
    Transition(
        None, Phase.FALLEN, "fall_margin", "step", "fall", BOTH,
        "hip below the fall height, torso pitch beyond its bound, or a non-finite state",
    ),
)  # fmt: skip


def transitions_from(
    phase: Phase,
    kind: GuardKind,
    contacts: ContactKind,
    table: tuple[Transition, ...] | None = None,
) -> tuple[Transition, ...]:
    """The edges of ``table`` (default :data:`TRANSITIONS`) leaving ``phase`` (or any phase).

    Those watched as ``kind`` on a plant whose contacts are ``contacts``.
    """
    return tuple(
        transition
        for transition in (TRANSITIONS if table is None else table)
        if transition.source in (phase, None)
        and transition.kind == kind
        and contacts in transition.contacts
    )
