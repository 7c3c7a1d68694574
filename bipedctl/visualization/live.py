"""A live Meshcat viewer: a localhost server, real-time playback and ``bipedctl view``.

:func:`start_viewer` runs meshcat's server as a child process bound to
127.0.0.1 only (meshcat's own launcher serves HTTP on every interface), in its
own session so a terminal's Ctrl-C reaches only us, and (on Linux) asking the
kernel to stop it if we die without cleaning up. :func:`stop_viewer` terminates
and reaps it. :func:`view_command` wires this into ``bipedctl view`` so Ctrl-C
(SIGINT) and SIGTERM end it cleanly with no server left behind.

The simulator is imported on first use: replaying a run folder needs none.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import selectors
import signal
import subprocess
import sys
import threading
import time
import webbrowser
from collections.abc import Iterator
from pathlib import Path
from types import FrameType
from typing import Any

from bipedctl.hybrid.trajectory import Trajectory, TrajectoryFileError, run_robot
from bipedctl.model import Robot
from bipedctl.visualization._deps import ViewerError, require
from bipedctl.visualization.scene import (
    Scene,
    build_scene,
    compute_frames,
    frame_indices,
    show_frame,
)

#: How long the server may take to start, and to stop once terminated [s].
SERVER_START_TIMEOUT_S = 30.0
SERVER_STOP_TIMEOUT_S = 3.0
#: Pause between two loops of a replay [s].
LOOP_PAUSE_S = 0.5

# The server, run with ``python -u -c``: die with the parent (Linux), bind HTTP to
# 127.0.0.1, then meshcat's own entry point (it prints zmq_url= and web_url= lines).
_SERVER_CODE = """\
import functools, os, signal, sys
if sys.platform.startswith("linux"):
    import ctypes
    ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    if os.getppid() != int(sys.argv[1]):
        sys.exit(0)
import tornado.web
tornado.web.Application.listen = functools.partialmethod(
    tornado.web.Application.listen, address="127.0.0.1"
)
sys.argv = sys.argv[:1]
from meshcat.servers.zmqserver import main
main()
"""
# The server logs this on stderr when a browser's websocket opens.
_BROWSER_OPENED = b"opened:"


def start_viewer(timeout_s: float = SERVER_START_TIMEOUT_S) -> Any:
    """Start a meshcat server on localhost and return a ``meshcat.Visualizer`` on it.

    The server process is ``viewer.window.server_proc``; always stop it with
    :func:`stop_viewer`.

    Raises:
        ViewerError: The server did not start within ``timeout_s``.
    """
    visualizer = require("meshcat.visualizer")
    require("tornado")
    proc = subprocess.Popen(
        [sys.executable, "-u", "-c", _SERVER_CODE, str(os.getpid())],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        zmq_url = _read_zmq_url(proc, timeout_s)
        with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL itself
            window = visualizer.ViewerWindow(zmq_url=zmq_url, start_server=False, server_args=[])
    except BaseException:
        _stop_process(proc)
        raise
    window.server_proc = proc
    return visualizer.Visualizer(window=window)


def _read_zmq_url(proc: subprocess.Popen[bytes], timeout_s: float) -> str:
    """Read the server's ``zmq_url=...`` line from its stdout."""
    assert proc.stdout is not None
    deadline = time.monotonic() + timeout_s
    output = b""
    with selectors.DefaultSelector() as selector:
        selector.register(proc.stdout, selectors.EVENT_READ)
        while time.monotonic() < deadline:
            match = re.search(rb"^zmq_url=(\S+)$", output, re.MULTILINE)
            if match:
                return match.group(1).decode()
            if selector.select(0.1):
                chunk = os.read(proc.stdout.fileno(), 4096)
                if not chunk:
                    break
                output += chunk
    _stop_process(proc)
    errors = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
    raise ViewerError(
        f"the meshcat server did not start (exit code {proc.returncode}): {errors.strip()}",
        "check that meshcat, pyzmq and tornado import, and that 127.0.0.1 has free ports",
    )


def _stop_process(proc: subprocess.Popen[bytes]) -> None:
    """SIGTERM, then SIGKILL after SERVER_STOP_TIMEOUT_S; always reaped."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=SERVER_STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def stop_viewer(viewer: Any) -> None:
    """Close the viewer's connection, then terminate and reap its server (if it has one)."""
    window = viewer.window
    socket = getattr(window, "zmq_socket", None)
    if socket is not None:
        socket.close(linger=0)
    proc = getattr(window, "server_proc", None)
    if proc is None:
        return
    _stop_process(proc)
    for stream in (proc.stdout, proc.stderr):
        if stream is not None:
            stream.close()


def wait_for_browser(viewer: Any, poll_s: float = 0.1) -> bool:
    """Block until a browser connects to the server of :func:`start_viewer`.

    meshcat's own ``Visualizer.wait()`` was seen to leave its server deaf to the
    next command once a scene had been sent (meshcat 0.3.2, pyzmq 27, tornado
    6.6), so this watches the server's log for the browser's websocket instead.

    Returns:
        True once a browser is connected; False at once for a viewer whose server
        this process did not start (nothing to watch).

    Raises:
        ViewerError: The server exited.
    """
    proc = getattr(viewer.window, "server_proc", None)
    if proc is None or proc.stderr is None:
        return False
    log = b""
    with selectors.DefaultSelector() as selector:
        selector.register(proc.stderr, selectors.EVENT_READ)
        while _BROWSER_OPENED not in log:
            if not selector.select(poll_s):
                continue
            chunk = os.read(proc.stderr.fileno(), 4096)
            if not chunk:
                raise ViewerError(
                    f"the meshcat server exited (code {proc.wait()}) before a browser connected",
                    "start the viewer again",
                )
            log = log[-len(_BROWSER_OPENED) :] + chunk
    return True


def play(scene: Scene, traj: Trajectory, rate_hz: float = 30.0, *, loop: bool = False) -> int:
    """Show ``traj`` in a live viewer at real speed, frame by frame; blocks while playing.

    Frames are sent on a fixed schedule (frame k at k / rate_hz after the start),
    so a slow frame is caught up rather than stretching the run. With ``loop``
    it starts over until interrupted.

    Returns:
        The number of frames shown.
    """
    frames = compute_frames(scene, traj, rate_hz)
    shown = 0
    while True:
        start_s = time.monotonic()
        for k in range(len(frames)):
            delay_s = start_s + k / rate_hz - time.monotonic()
            if delay_s > 0:
                time.sleep(delay_s)
            show_frame(scene.viewer, frames, k)
            shown += 1
        if not loop or not len(frames):
            return shown
        time.sleep(LOOP_PAUSE_S)


def load_run(target: str | Path) -> tuple[Robot, Trajectory]:
    """The robot and trajectory named by a run folder, a ``.npz`` or a scenario.

    Args:
        target: A run folder holding ``trajectory.npz`` (as written by
            ``bipedctl run``), a trajectory ``.npz`` file, or a scenario name or
            TOML path, which is simulated first.

    Returns:
        The nominal robot (:func:`~bipedctl.hybrid.trajectory.run_robot`: with the
        feet the run walked on), and the trajectory.

    Raises:
        TrajectoryFileError: A folder without ``trajectory.npz``, or a bad file.
        ScenarioError: ``target`` is not a run and not a scenario.
    """
    path = Path(target)
    if path.is_dir():
        npz = path / "trajectory.npz"
        if not npz.is_file():
            raise TrajectoryFileError(
                f"run folder '{path}' has no trajectory.npz",
                "give a folder written by 'bipedctl run', a .npz file, or a scenario",
            )
        traj = Trajectory.load(npz)
    elif path.suffix == ".npz":
        traj = Trajectory.load(path)
    else:
        from bipedctl.hybrid import simulate
        from bipedctl.scenarios.scenario import load_scenario

        traj = simulate(load_scenario(target))
    return run_robot(traj), traj


class _Stopped(BaseException):
    """SIGINT or SIGTERM arrived (raised by :class:`_StopSignals`)."""


class _StopSignals:
    """While active, the first SIGINT/SIGTERM raises :class:`_Stopped`; later ones are ignored.

    Inside :meth:`deferred` a signal is only remembered and raised when the block
    ends, so the server's process handle is never lost between ``Popen`` and the
    caller's ``finally``; once stopping, further signals cannot interrupt the
    cleanup. Outside the main thread (where handlers cannot be set) this does
    nothing.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self._deferring = False
        self._pending: int | None = None
        self._stopping = False
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> _StopSignals:
        if threading.current_thread() is threading.main_thread():
            for signum in self.SIGNALS:
                self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(self, *exc_info: object) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self._stopping:
            return
        if self._deferring:
            self._pending = signum
            return
        self._stopping = True
        raise _Stopped(signum)

    @contextlib.contextmanager
    def deferred(self) -> Iterator[None]:
        """Hold signals back inside the block; raise a held one when it ends."""
        self._deferring = True
        try:
            yield
        finally:
            self._deferring = False
        if self._pending is not None and not self._stopping:
            self._stopping = True
            raise _Stopped(self._pending)

    def stopping(self) -> None:
        """Ignore signals from now on (cleanup in progress)."""
        self._stopping = True


def view_command(
    target: str | Path,
    *,
    open_browser: bool = False,
    loop: bool = False,
    rate_hz: float = 30.0,
    ghost: bool = True,
) -> int:
    """``bipedctl view TARGET``: play a run in a live Meshcat viewer until Ctrl-C.

    Starts a meshcat server on localhost, prints its URL (and the server's pid),
    waits for a browser to connect, plays the run at real speed (over and over
    with ``loop``), then keeps the last frame on screen. Ctrl-C (SIGINT) or
    SIGTERM ends it; the server process is terminated and reaped in every case.

    Args:
        target: Run folder, trajectory ``.npz`` or scenario (see :func:`load_run`).
        open_browser: Open the URL in the default browser.
        loop: Replay until interrupted.
        rate_hz: Frames per second sent to the viewer.
        ghost: Also draw the reference posture.

    Returns:
        0: an interrupted viewer is its normal end.
    """
    viewer = None
    with _StopSignals() as signals:
        try:
            robot, traj = load_run(target)
            frame_indices(traj.t_s, rate_hz)  # a bad rate fails before the server starts
            with signals.deferred():
                viewer = start_viewer()
            scene = build_scene(robot, viewer, ghost=ghost)
            frames = compute_frames(scene, traj, rate_hz)
            if len(frames):
                show_frame(viewer, frames, 0)
            url = viewer.url()
            print(f"meshcat server (pid {viewer.window.server_proc.pid}) at {url}", flush=True)
            print("waiting for a browser to connect; Ctrl-C to quit", flush=True)
            if open_browser:
                webbrowser.open(url, new=2)
            wait_for_browser(viewer)
            shown = play(scene, traj, rate_hz, loop=loop)
            print(f"played {shown} frames at {rate_hz:g} Hz; Ctrl-C to quit", flush=True)
            while True:
                time.sleep(3600)
        except (KeyboardInterrupt, _Stopped):
            print("viewer stopped", flush=True)
        finally:
            signals.stopping()
            if viewer is not None:
                stop_viewer(viewer)
    return 0
