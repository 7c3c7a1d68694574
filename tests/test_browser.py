"""End to end: animation.html in headless Chromium, and the live viewer of ``bipedctl view``.

Chromium is the Debian package ``chromium`` (``apt-get install chromium``), or any
Chrome/Chromium named by ``BIPEDCTL_CHROMIUM``. One browser is driven over the
DevTools protocol (a minimal websocket client from the standard library, below):
the page is opened over file:// with every host name unresolvable, so it cannot
use the network; animation time is read and set through the page's viewer. With
``BIPEDCTL_WRITE_DOCS_SCREENSHOT=1`` the double-support screenshot is saved as
``docs/images/animation.png``.

The live-viewer tests need no Chromium: a websocket client stands in for the
browser (meshcat's server then streams the frames to it); they use localhost ports.
"""

from __future__ import annotations

import base64
import io
import json
import os
import queue
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.request
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import numpy as np
import pytest
from PIL import Image

import bipedctl as bc
from bipedctl.visualization import write_html

WIDTH_PX, HEIGHT_PX = 800, 600
#: Animation instants of the two screenshots [s]: single support, double support.
SSP_TIME_S, DSP_TIME_S = 0.10, 0.60
DOCS_IMAGE = Path(__file__).resolve().parents[1] / "docs" / "images" / "animation.png"
_CANDIDATES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
_TIMEOUT_S = 60.0


def find_chromium() -> str | None:
    """Path of a Chromium/Chrome executable, or None."""
    named = os.environ.get("BIPEDCTL_CHROMIUM")
    if named:
        return shutil.which(named) or (named if Path(named).is_file() else None)
    for name in _CANDIDATES:
        path = shutil.which(name)
        if path:
            return path
    return None


CHROMIUM = find_chromium()
NO_CHROMIUM = "headless Chromium not found: apt-get install chromium (or set BIPEDCTL_CHROMIUM)"


# -- a minimal websocket client and DevTools client -----------------------------------


class WebSocket:
    """A client websocket (RFC 6455): masked text frames out, whole messages in."""

    def __init__(self, url: str, timeout_s: float = _TIMEOUT_S) -> None:
        """Connect to ``ws://host:port/path`` and upgrade."""
        parts = urlsplit(url)
        self._socket = socket.create_connection((parts.hostname, parts.port), timeout=timeout_s)
        key = base64.b64encode(os.urandom(16)).decode()
        request = (
            f"GET {parts.path or '/'} HTTP/1.1\r\nHost: {parts.netloc}\r\n"
            "Upgrade: websocket\r\nConnection: Upgrade\r\n"
            f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n"
        )
        self._socket.sendall(request.encode())
        response = b""
        while b"\r\n\r\n" not in response:
            chunk = self._socket.recv(4096)
            if not chunk:
                raise ConnectionError(f"{url} closed during the handshake")
            response += chunk
        head, self._buffer = response.split(b"\r\n\r\n", 1)
        assert b" 101 " in head.split(b"\r\n")[0], head

    def close(self) -> None:
        """Drop the connection."""
        self._socket.close()

    def send(self, text: str) -> None:
        """Send one text message."""
        payload = text.encode()
        size = len(payload)
        if size < 126:
            header = bytes([0x81, 0x80 | size])
        elif size < 1 << 16:
            header = bytes([0x81, 0x80 | 126]) + size.to_bytes(2, "big")
        else:
            header = bytes([0x81, 0x80 | 127]) + size.to_bytes(8, "big")
        mask = os.urandom(4)
        masked = bytes(byte ^ mask[i % 4] for i, byte in enumerate(payload))
        self._socket.sendall(header + mask + masked)

    def _read(self, count: int) -> bytes:
        while len(self._buffer) < count:
            chunk = self._socket.recv(1 << 16)
            if not chunk:
                raise ConnectionError("websocket closed")
            self._buffer += chunk
        data, self._buffer = self._buffer[:count], self._buffer[count:]
        return data

    def receive(self) -> bytes:
        """The next text or binary message (pings and pongs skipped)."""
        message = b""
        while True:
            first, second = self._read(2)
            size = second & 0x7F
            if size == 126:
                size = int.from_bytes(self._read(2), "big")
            elif size == 127:
                size = int.from_bytes(self._read(8), "big")
            payload = self._read(size)  # server frames are not masked
            opcode = first & 0x0F
            if opcode == 0x8:
                raise ConnectionError("websocket closed")
            if opcode in (0x0, 0x1, 0x2):
                message += payload
                if first & 0x80:
                    return message


class DevTools:
    """One page target of Chromium, driven over its DevTools websocket."""

    def __init__(self, ws_url: str) -> None:
        """Connect to the page's ``webSocketDebuggerUrl``."""
        self._socket = WebSocket(ws_url)
        self._id = 0
        self.events: list[dict[str, Any]] = []

    def close(self) -> None:
        """Drop the connection."""
        self._socket.close()

    def _receive(self) -> dict[str, Any]:
        return json.loads(self._socket.receive())

    def call(self, method: str, **params: Any) -> dict[str, Any]:
        """Send a command and return its result (events met meanwhile are kept)."""
        self._id += 1
        self._socket.send(json.dumps({"id": self._id, "method": method, "params": params}))
        while True:
            message = self._receive()
            if message.get("id") == self._id:
                assert "error" not in message, message
                return message.get("result", {})
            self.events.append(message)

    def wait_event(self, method: str) -> dict[str, Any]:
        """The next event named ``method`` (one already received counts)."""
        for index, event in enumerate(self.events):
            if event.get("method") == method:
                return self.events.pop(index)
        while True:
            message = self._receive()
            if message.get("method") == method:
                return message
            self.events.append(message)

    def evaluate(self, expression: str) -> Any:
        """Value of a JS expression (promises awaited)."""
        result = self.call(
            "Runtime.evaluate", expression=expression, awaitPromise=True, returnByValue=True
        )
        assert "exceptionDetails" not in result, result
        return result["result"].get("value")

    def blank(self) -> None:
        """Leave the page for about:blank (a page left open renders on; a playing one, a core)."""
        self.call("Page.navigate", url="about:blank")
        self.wait_event("Page.loadEventFired")

    def open(self, url: str) -> None:
        """Load ``url`` as a new document and wait for its load event and a rendered frame."""
        self.blank()
        self.call("Page.navigate", url=url)
        self.wait_event("Page.loadEventFired")
        self.next_frames()

    def next_frames(self) -> None:
        """Wait for two animation frames, so the last change is on screen."""
        self.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")

    def screenshot(self, path: Path | None = None) -> np.ndarray:
        """The viewport as an RGB array (H, W, 3); also written to ``path`` if given."""
        png = base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])
        if path is not None:
            path.write_bytes(png)
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def launch_chromium(profile: Path) -> tuple[subprocess.Popen[bytes], str]:
    """Start headless Chromium with a DevTools port; return it and its page's websocket URL."""
    assert CHROMIUM is not None
    command = [
        CHROMIUM,
        "--headless=new",
        "--disable-gpu",
        "--enable-unsafe-swiftshader",
        "--use-angle=swiftshader",
        "--no-sandbox",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        "--hide-scrollbars",
        "--host-resolver-rules=MAP * ~NOTFOUND",  # no network: every host name fails
        "--remote-debugging-address=127.0.0.1",
        "--remote-debugging-port=0",
        f"--user-data-dir={profile}",
        f"--window-size={WIDTH_PX},{HEIGHT_PX}",
        "about:blank",
    ]
    proc = subprocess.Popen(
        command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    port_file = profile / "DevToolsActivePort"
    deadline = time.monotonic() + _TIMEOUT_S
    while not (port_file.is_file() and port_file.read_text().count("\n") >= 1):
        assert proc.poll() is None, f"chromium exited with code {proc.returncode}"
        assert time.monotonic() < deadline, "chromium did not open its DevTools port"
        time.sleep(0.05)
    port = int(port_file.read_text().splitlines()[0])
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=_TIMEOUT_S) as r:
        targets = json.load(r)
    page = next(target for target in targets if target["type"] == "page")
    return proc, page["webSocketDebuggerUrl"]


@pytest.fixture(scope="module")
def paper_traj(simulated: Callable[[bc.Scenario], bc.Trajectory]) -> bc.Trajectory:
    """The paper scenario's run: the page's animation and the live viewer's run folder."""
    return simulated(bc.load_scenario("paper"))


@pytest.fixture(scope="module")
def page_url(paper_traj: bc.Trajectory, tmp_path_factory: pytest.TempPathFactory) -> str:
    traj = paper_traj
    robot = bc.load_robot(traj.record.robot.source)
    path = write_html(robot, traj, tmp_path_factory.mktemp("html") / "animation.html")
    return path.resolve().as_uri()


@pytest.fixture(scope="module")
def browser(tmp_path_factory: pytest.TempPathFactory) -> Iterator[DevTools]:
    if CHROMIUM is None:
        pytest.skip(NO_CHROMIUM)
    proc, ws_url = launch_chromium(tmp_path_factory.mktemp("chromium-profile"))
    devtools = DevTools(ws_url)
    try:
        devtools.call("Page.enable")
        devtools.call(
            "Emulation.setDeviceMetricsOverride",
            width=WIDTH_PX,
            height=HEIGHT_PX,
            deviceScaleFactor=1,
            mobile=False,
        )
        yield devtools
    finally:
        devtools.close()
        os.killpg(proc.pid, signal.SIGTERM)  # the browser and its renderer/GPU children
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


@pytest.fixture(scope="module")
def shots(browser: DevTools, page_url: str, tmp_path_factory: pytest.TempPathFactory) -> Any:
    """Screenshots at SSP_TIME_S (opened with ``#t=``) and DSP_TIME_S (seeked from JS)."""
    folder = tmp_path_factory.mktemp("shots")
    browser.open(f"{page_url}#t={SSP_TIME_S}")
    state = browser.evaluate(
        "({playing: viewer.animator.playing, times: viewer.animator.actions.map(a => a.time),"
        " duration: viewer.animator.duration})"
    )
    ssp = browser.screenshot(folder / "ssp.png")
    browser.evaluate(f"viewer.animator.seek({DSP_TIME_S})")
    browser.next_frames()
    dsp = browser.screenshot(folder / "dsp.png")
    browser.blank()
    if os.environ.get("BIPEDCTL_WRITE_DOCS_SCREENSHOT") == "1":
        DOCS_IMAGE.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(folder / "dsp.png", DOCS_IMAGE)
    return {"ssp": ssp, "dsp": dsp, "state": state}


def robot_pixels(image: np.ndarray) -> dict[str, np.ndarray]:
    """Masks of the URDF's colours: blue torso, orange left leg, green right leg.

    The background, ground and ruler are greys (channel spread < 30); the robot's
    materials are saturated and shaded, so hues are tested, not exact colours.
    """
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    return {
        "torso": (b - r > 60) & (b - g > 25) & (b > 110),
        "left_leg": (r - b > 70) & (r - g > 30),
        "right_leg": (g - r > 35) & (g - b > 35),
    }


def contact_pixels(image: np.ndarray) -> np.ndarray:
    """Pixels of the unlit contact-sole colour, RGB (12, 204, 229)."""
    return (np.abs(image - np.array([12, 204, 229])) < 25).all(axis=-1)


@pytest.mark.slow
def test_url_time_opens_the_page_paused_there(shots: dict[str, Any]) -> None:
    state = shots["state"]
    assert state["playing"] is False
    assert len(state["times"]) > 20  # one action per animated node
    assert state["times"] == pytest.approx([SSP_TIME_S] * len(state["times"]))
    assert state["duration"] == pytest.approx(19 / 30, abs=1e-6)  # 20 frames at 30 Hz


@pytest.mark.slow
def test_screenshots_at_two_times_differ(shots: dict[str, Any]) -> None:
    ssp, dsp = shots["ssp"], shots["dsp"]
    assert ssp.shape == dsp.shape == (HEIGHT_PX, WIDTH_PX, 3)
    changed = np.abs(ssp - dsp).max(axis=-1) > 30
    assert changed.sum() > 2000, changed.sum()


@pytest.mark.parametrize("name", ["ssp", "dsp"])
def test_robot_is_drawn_in_front_of_the_camera(shots: dict[str, Any], name: str) -> None:
    image = shots[name]
    # The camera follows the hip: the robot stands in the middle third of the view,
    # torso above the legs. The GUI bar (top) and the legend (bottom) are left out.
    rows, columns = slice(25, HEIGHT_PX - 40), slice(WIDTH_PX // 3, 2 * WIDTH_PX // 3)
    masks = robot_pixels(image)
    for part, mask in masks.items():
        inside = mask[rows, columns].sum()
        assert inside > (1000 if part == "torso" else 300), (part, inside)
        outside = mask[rows].sum() - inside
        assert outside < 0.02 * inside, (part, outside)
    torso_rows = np.nonzero(masks["torso"][rows, columns].any(axis=1))[0]
    leg_rows = np.nonzero(masks["left_leg"][rows, columns].any(axis=1))[0]
    assert np.median(torso_rows) < np.median(leg_rows)


def test_contact_soles_light_up_with_the_contact_log(shots: dict[str, Any]) -> None:
    # Single support: one sole on the ground; double support: both.
    one, two = contact_pixels(shots["ssp"]).sum(), contact_pixels(shots["dsp"]).sum()
    assert one > 150, one
    assert two > 1.6 * one, (one, two)


@pytest.fixture
def page(browser: DevTools) -> Iterator[DevTools]:
    """The browser, left on about:blank after the test."""
    yield browser
    browser.blank()


@pytest.mark.slow
def test_animation_plays_by_itself_at_real_speed(page: DevTools, page_url: str) -> None:
    page.open(page_url)
    assert page.evaluate("viewer.animator.playing") is True
    # Restart it, then compare animation time with wall-clock time over 0.25 s, read
    # in an animation frame (after the viewer's own update of that frame).
    ratio = page.evaluate(
        "new Promise(resolve => {"
        " viewer.animator.reset(); viewer.animator.play(); const start = performance.now();"
        " setTimeout(() => requestAnimationFrame(() => resolve(viewer.animator.actions[0].time"
        " / ((performance.now() - start) / 1000))), 250); })"
    )
    assert 0.7 < ratio < 1.2, ratio
    first = page.screenshot()
    time.sleep(0.2)
    page.next_frames()
    second = page.screenshot()
    assert (np.abs(first - second).max(axis=-1) > 30).sum() > 500


# -- the live viewer: `bipedctl view` -----------------------------------------------


class LineReader:
    """The lines a child process prints, read in a thread so waiting can time out."""

    def __init__(self, stream: Any) -> None:
        """Start reading ``stream`` (text mode) until it closes."""
        self.lines: list[str] = []
        self._queue: queue.Queue[str | None] = queue.Queue()
        self._thread = threading.Thread(target=self._run, args=(stream,), daemon=True)
        self._thread.start()

    def _run(self, stream: Any) -> None:
        for line in stream:
            self._queue.put(line)
        self._queue.put(None)

    def wait_for(self, pattern: str, timeout_s: float = _TIMEOUT_S) -> re.Match[str]:
        """The first line (from now on) matching ``pattern``."""
        deadline = time.monotonic() + timeout_s
        while True:
            remaining = deadline - time.monotonic()
            assert remaining > 0, f"no line matching {pattern!r} in {self.lines}"
            try:
                line = self._queue.get(timeout=remaining)
            except queue.Empty:
                continue
            assert line is not None, f"output ended without {pattern!r}: {self.lines}"
            self.lines.append(line)
            match = re.search(pattern, line)
            if match:
                return match


def process_is_running(pid: int) -> bool:
    """Whether ``pid`` exists and is not a zombie."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False
    return "State:\tZ" not in status


def start_view(target: str) -> tuple[subprocess.Popen[str], LineReader, int, str]:
    """Run ``view_command(target)`` in a child; return it, its output, the server pid and URL."""
    code = (
        "import sys; from bipedctl.visualization import view_command as v; sys.exit(v(sys.argv[1]))"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code, target],
        stdout=subprocess.PIPE,
        text=True,
        start_new_session=True,  # our signals reach this child only
    )
    output = LineReader(proc.stdout)
    match = output.wait_for(r"meshcat server \(pid (\d+)\) at (http://\S+)")
    return proc, output, int(match.group(1)), match.group(2)


def stop_view(proc: subprocess.Popen[str], output: LineReader, signum: int) -> None:
    """Send ``signum`` and check the command ends cleanly."""
    proc.send_signal(signum)
    output.wait_for(r"^viewer stopped")
    assert proc.wait(timeout=_TIMEOUT_S) == 0


@pytest.fixture(scope="module")
def run_folder(paper_traj: bc.Trajectory, tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("run")
    paper_traj.save(folder / "trajectory.npz")
    return folder


@pytest.mark.slow
def test_view_plays_to_a_browser_and_stops_its_server_on_sigint(run_folder: Path) -> None:
    proc, output, server_pid, url = start_view(str(run_folder))
    try:
        assert process_is_running(server_pid)
        assert Path(f"/proc/{server_pid}/cmdline").read_bytes().find(b"meshcat") >= 0
        assert url.startswith("http://127.0.0.1:")
        received = []

        def browser() -> None:
            socket = WebSocket("ws://" + urlsplit(url).netloc + "/")
            try:
                while True:
                    received.append(socket.receive())
            except (ConnectionError, OSError):
                pass
            finally:
                socket.close()

        threading.Thread(target=browser, daemon=True).start()
        played = output.wait_for(r"^played (\d+) frames")
        frames = int(played.group(1))
        assert frames == 20  # 0.636 s at 30 Hz
        # The scene, then every frame: a transform per robot and ghost geometry at least.
        assert len(received) > frames * 14, len(received)
        stop_view(proc, output, signal.SIGINT)
        assert not process_is_running(server_pid), "the meshcat server outlived the viewer"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.mark.slow
def test_view_stops_its_server_on_sigterm_while_waiting_for_a_browser() -> None:
    proc, output, server_pid, _ = start_view("paper")  # a scenario: simulated first
    try:
        output.wait_for(r"waiting for a browser")
        assert process_is_running(server_pid)
        stop_view(proc, output, signal.SIGTERM)
        assert not process_is_running(server_pid), "the meshcat server outlived the viewer"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
