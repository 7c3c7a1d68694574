"""SIGTERM handled like Ctrl-C: a batch queue's or ``kill``'s stop keeps the work done.

A batch queue (SLURM, PBS ...) ending a job and ``kill PID`` send SIGTERM, whose
default action ends the process at once: a run loses its samples, a sweep the
rows it has not stored yet. Inside :func:`sigterm_as_interrupt` SIGTERM raises
:class:`Terminated`, a ``KeyboardInterrupt``, in the main thread, so every path
that keeps Ctrl-C's work (the partial run written and marked incomplete, the
finished rows stored) keeps a SIGTERM's too. Only the first SIGTERM raises: later
ones arrive while that work is being saved and are ignored. Inside
:func:`deferred` (writing a run folder) a SIGTERM waits for the block to end.
The command then exits with 128 + the signal's number (:func:`exit_code`): 130
for Ctrl-C, 143 for SIGTERM, as a shell reports a process the signal ended.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived: stop as for Ctrl-C."""


class _State:
    """The signal received (None yet), the depth of :func:`deferred`, a held SIGTERM."""

    received: int | None = None
    deferring = 0
    held = False


def _handle(signum: int, frame: FrameType | None) -> None:
    first = _State.received is None
    _State.received = signum
    if _State.deferring:
        _State.held = True
    elif first:
        raise Terminated("SIGTERM")


@contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """For the length of the block, SIGTERM raises :class:`Terminated` (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _State.received, _State.deferring, _State.held = None, 0, False
    previous = signal.signal(signal.SIGTERM, _handle)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@contextmanager
def deferred() -> Iterator[None]:
    """Hold a SIGTERM back until the block ends (files written whole), then raise it."""
    _State.deferring += 1
    try:
        yield
    finally:
        _State.deferring -= 1
    if not _State.deferring and _State.held:
        _State.held = False
        raise Terminated("SIGTERM")


def interruption() -> str:
    """What stopped the command, for messages: "SIGTERM" or "Ctrl-C"."""
    return "SIGTERM" if _State.received == signal.SIGTERM else "Ctrl-C"


def exit_code() -> int:
    """128 + the number of the signal that stopped the command (130 for Ctrl-C, 143 SIGTERM)."""
    return 128 + (_State.received or signal.SIGINT)
