"""Screenshots of a web page with headless Chromium, driven over the DevTools protocol on a pipe (no rospy).

``chromium --screenshot`` shoots once the page has loaded, which for meshcat
is before the scene has come over the websocket. This module starts
Chromium with ``--remote-debugging-pipe`` (the protocol on file descriptors
3 and 4: no debugging port is opened), opens the page, waits until a
JavaScript condition holds (e.g. the meshcat scene holds the robot's meshes)
and captures the viewport as PNG. WebGL runs on SwiftShader (CPU).

A tool of the tests (``tests/tools``), also used by the bench and ``docs/make_viewer_media.py``.
"""

from __future__ import annotations

import base64
import fcntl
import json
import os
import select
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: Browser executables tried in this order.
BROWSERS: tuple[str, ...] = ("chromium", "chromium-browser", "google-chrome")
#: Flags for a quiet, isolated, software-rendered headless browser.
FLAGS: tuple[str, ...] = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-extensions",
    "--no-first-run",
    "--no-default-browser-check",
    "--mute-audio",
    "--remote-debugging-pipe",
)
#: How often a wait condition is evaluated, s.
_POLL = 0.1
#: Longest wait for the browser's answer to one command, s: a hang, not a busy machine (seen: over 30 s at load 24).
CALL_TIMEOUT = 120.0


class BrowserError(RuntimeError):
    """The browser is missing, died, or a page did not become ready in time."""


def find_browser() -> str | None:
    """Path of a Chromium-like browser on PATH, or None."""
    for name in BROWSERS:
        path = shutil.which(name)
        if path:
            return path
    return None


def _high_fd(fd: int) -> int:
    """``fd`` moved to a number >= 10 (so that the child's 3 and 4 cannot collide with it); the old one closed."""
    moved = fcntl.fcntl(fd, fcntl.F_DUPFD, 10)
    os.close(fd)
    return moved


@dataclass
class _Pipe:
    """The DevTools protocol over two pipes: NUL-terminated JSON messages."""

    to_browser: int
    from_browser: int
    buffer: bytes = b""
    next_id: int = 0

    def send(self, method: str, params: dict[str, Any] | None = None, session: str | None = None) -> int:
        self.next_id += 1
        message: dict[str, Any] = {"id": self.next_id, "method": method, "params": params or {}}
        if session:
            message["sessionId"] = session
        os.write(self.to_browser, json.dumps(message).encode() + b"\0")
        return self.next_id

    def _read_message(self, deadline: float) -> dict[str, Any]:
        while b"\0" not in self.buffer:
            remaining = deadline - time.monotonic()
            if remaining <= 0.0 or not select.select([self.from_browser], [], [], remaining)[0]:
                raise BrowserError("no answer from the browser in time")
            chunk = os.read(self.from_browser, 1 << 20)
            if not chunk:
                raise BrowserError("the browser closed its DevTools pipe (did it crash?)")
            self.buffer += chunk
        raw, _, self.buffer = self.buffer.partition(b"\0")
        return json.loads(raw)

    def call(
        self,
        method: str,
        params: dict[str, Any] | None = None,
        session: str | None = None,
        timeout: float = CALL_TIMEOUT,
    ) -> dict[str, Any]:
        """Send a command and return its result; BrowserError on a protocol error."""
        request = self.send(method, params, session)
        deadline = time.monotonic() + timeout
        while True:
            message = self._read_message(deadline)
            if message.get("id") != request:
                continue
            if "error" in message:
                raise BrowserError(f"{method}: {message['error'].get('message', message['error'])}")
            return message.get("result", {})


class HeadlessBrowser:
    """One headless Chromium with one page; use as a context manager.

    ``width`` x ``height`` is the viewport in CSS pixels (device scale 1).
    """

    def __init__(self, width: int = 800, height: int = 600, executable: str | None = None) -> None:
        browser = executable or find_browser()
        if browser is None:
            raise BrowserError(f"no browser found on PATH (tried {', '.join(BROWSERS)})")
        self._profile = tempfile.TemporaryDirectory(prefix="l8_chromium_")
        to_read, to_browser = os.pipe()
        from_browser, to_write = os.pipe()
        child_in, child_out = _high_fd(to_read), _high_fd(to_write)
        # Chromium reads commands on fd 3 and writes answers on fd 4.
        redirect = f'exec 3<&{child_in} 4>&{child_out} {child_in}<&- {child_out}>&-; exec "$0" "$@"'
        self._process = subprocess.Popen(
            [
                "/bin/bash",
                "-c",
                redirect,
                browser,
                *FLAGS,
                f"--user-data-dir={self._profile.name}",
                f"--window-size={width},{height}",
                "about:blank",
            ],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            pass_fds=(child_in, child_out),
            start_new_session=True,
        )
        os.close(child_in)
        os.close(child_out)
        self._pipe = _Pipe(to_browser=to_browser, from_browser=from_browser)
        try:
            self._session = self._open_page(width, height)
        except BrowserError:
            self.close()
            raise

    def _open_page(self, width: int, height: int) -> str:
        targets = self._pipe.call("Target.getTargets")["targetInfos"]
        pages = [t for t in targets if t.get("type") == "page"]
        if pages:
            target = pages[0]["targetId"]
        else:
            target = self._pipe.call("Target.createTarget", {"url": "about:blank"})["targetId"]
        session = self._pipe.call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        self._pipe.call("Page.enable", session=session)
        self._pipe.call("Runtime.enable", session=session)
        self._pipe.call(
            "Emulation.setDeviceMetricsOverride",
            {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False},
            session=session,
        )
        return session

    def goto(self, url: str) -> None:
        """Navigate the page to ``url``."""
        result = self._pipe.call("Page.navigate", {"url": url}, session=self._session)
        if result.get("errorText"):
            raise BrowserError(f"cannot open {url}: {result['errorText']}")

    def evaluate(self, expression: str) -> Any:
        """The value of a JavaScript expression in the page (JSON-serialisable values only)."""
        result = self._pipe.call(
            "Runtime.evaluate",
            {"expression": expression, "returnByValue": True, "awaitPromise": True},
            session=self._session,
        )
        if "exceptionDetails" in result:
            return None
        return result.get("result", {}).get("value")

    def wait_for(self, expression: str, timeout: float) -> Any:
        """Poll a JavaScript expression until it is truthy; its value, BrowserError after ``timeout`` s."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            value = self.evaluate(expression)
            if value:
                return value
            time.sleep(_POLL)
        raise BrowserError(f"page not ready after {timeout} s: {expression} stayed false")

    def screenshot(self, path: Path) -> Path:
        """Capture the viewport as PNG into ``path``."""
        result = self._pipe.call("Page.captureScreenshot", {"format": "png"}, session=self._session)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(base64.b64decode(result["data"]))
        return path

    def close(self) -> None:
        """Stop the browser and remove its profile."""
        if self._process.poll() is None:
            try:
                self._pipe.send("Browser.close")
            except OSError:
                pass
            try:
                self._process.wait(5.0)
            except subprocess.TimeoutExpired:
                self._process.kill()
                self._process.wait()
        for fd in (self._pipe.to_browser, self._pipe.from_browser):
            try:
                os.close(fd)
            except OSError:
                pass
        self._profile.cleanup()

    def __enter__(self) -> HeadlessBrowser:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
