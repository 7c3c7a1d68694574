"""Errors raised by bipedctl.

Every error is a :class:`BipedctlError`. Each subclass is raised for one kind of
bad input and its message names the offending item and says how to fix it, so a
user can act on it without reading the source.
"""

from __future__ import annotations


class BipedctlError(Exception):
    """Base class of every error raised on purpose by bipedctl.

    Args:
        problem: What is wrong, naming the item (file, key, joint, frame ...).
        fix: What the user should do about it.
    """

    def __init__(self, problem: str, fix: str | None = None) -> None:
        """Format the message as the problem, then an indented ``fix:`` line."""
        self.problem = problem
        self.fix = fix
        super().__init__(problem if fix is None else f"{problem}\n  fix: {fix}")


class RobotNotFoundError(BipedctlError):
    """A robot name, URDF file or spec file could not be found."""


class SpecError(BipedctlError):
    """A robot spec (TOML) is malformed: unknown key, wrong type, bad value."""


class URDFError(BipedctlError):
    """A URDF is not a planar biped bipedctl can model (frames, axes, inertials)."""


class ConfigurationError(BipedctlError):
    """A numerical argument (state, stance side, scale factor ...) is invalid."""


class GaitInfeasible(BipedctlError):
    """A planned gait the robot cannot follow: a target out of reach or a limit exceeded.

    Args:
        problem: What fails, when and by how much.
        fix: What to change (the message gives the largest feasible step length).
        report: The gait's feasibility report (``bipedctl.gait.FeasibilityReport``).
        max_step_length_m: Largest feasible step length with the other gait
            parameters fixed [m], or None if there is none.
    """

    def __init__(
        self,
        problem: str,
        fix: str | None = None,
        *,
        report: object | None = None,
        max_step_length_m: float | None = None,
    ) -> None:
        """Keep the report and the largest feasible step length for callers."""
        super().__init__(problem, fix)
        self.report = report
        self.max_step_length_m = max_step_length_m


class ControllerError(BipedctlError):
    """A controller cannot be found, built or run: unknown name, bad parameter, bad plug-in."""


class RunAborted(BipedctlError):
    """A run stopped before its end; :attr:`trajectory` holds the samples logged so far.

    Its ``meta["outcome"]`` says why ("controller failed", "interrupted") and
    ``meta["complete"]`` is false.

    Args:
        problem: What stopped the run, when and in which phase.
        fix: What to do about it.
        trajectory: The partial run (``bipedctl.Trajectory``).
    """

    def __init__(self, problem: str, fix: str | None = None, *, trajectory: object) -> None:
        """Keep the partial trajectory for the caller to save."""
        super().__init__(problem, fix)
        self.trajectory = trajectory


class RunInterrupted(RunAborted):
    """Ctrl-C (KeyboardInterrupt) stopped a run; the samples so far are kept."""


class ControllerContractError(ControllerError, AssertionError):
    """A controller breaks the contract checked by ``check_controller`` (shape, reset, ...)."""


class ControllerFailure(RunAborted, ControllerError):
    """A controller raised or returned a bad command mid-run; the samples so far are kept."""


class ActuationError(BipedctlError):
    """A torque was asked of an actuator the robot does not have (e.g. an ankle motor)."""
