"""The lab console's core (no rospy): plot presets, server-side decimation, control requests, origin checks.

The console is the web viewer's page ``/console/``: the 3D view (meshcat) with
strip charts of topic fields beside it and the lab's controls. Three parts
cooperate:

* the web server (``meshcat_server``'s child process, ``console_server``)
  serves the page and checks every request's Host and Origin headers
  (``check_same_origin``);
* the viewer node (``console_ros``) subscribes the plotted topics, keeps
  about ``POINTS_PER_SECOND`` samples a second per field (``Decimator``) and
  calls the simulator's services for the controls (``ControlRequest``);
* the page (``console_page/``) draws the charts with plotly.js.

Field syntax, checks and error messages are ``topic_plot``'s (``plot_topics``):
one chart per argument, arguments separated by spaces as on plot_topics'
command line (``/ur5/contact_force/wrench/force/z /ur5/ee_pose/position/z,/ur5/ee_pose_des/position/z``).
Times are ROS (simulated) time in s.
"""
from __future__ import annotations

import math
import shlex
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence
from urllib.parse import urlsplit

from .topic_plot import SpecSyntaxError

#: Samples a second per plotted field sent to the browser (simulated and, through the
#: subscriber's batching, wall seconds): a 1 kHz topic costs the browser about this many.
POINTS_PER_SECOND = 60.0

#: What the console plots when the launch gives no ``plot``, per exercise.
DEFAULT_PLOTS: dict[str, str] = {
    "1.1": "/ur5/joint_states/position[0]:position[1]:position[2]",
    "1.2": "/ur5/joint_states/position[0]:position[1]:position[2]",
    "1.3": "/ur5/ee_pose/position/x:y:z",
    "1.4": "/ur5/ee_pose/position/x:y:z",
    "1.5": "/ur5/ee_pose/position/x:y:z",
    "2.3": "/ur5/contact_force/wrench/force/z /ur5/ee_pose/position/z,/ur5/ee_pose_des/position/z",
    "2.4": "/ur5/contact_force/wrench/force/z /ur5/ee_pose/position/z,/ur5/ee_pose_des/position/z",
    "2.5": "/ur5/payload_estimate/data",
    "3": "/ur5/ee_pose/position/x:y:z",
}
#: Without an exercise: the wrist F/T sensor.
FALLBACK_PLOT = "/ur5/wrench/wrench/force/x:y:z"

#: Loopback names a browser may use to reach the console (Host header, any port: an ssh tunnel may remap it).
LOOPBACK_HOSTS = frozenset({"127.0.0.1", "localhost", "[::1]"})

#: Bounds on the controls (a typo must not throw the arm across the room).
MAX_PUSH_FORCE = 500.0
MAX_PUSH_DURATION = 60.0
MAX_PAYLOAD_MASS = 20.0
#: Actions the page can ask for.
CONTROL_ACTIONS = ("push", "payload", "pause", "resume", "home")


def default_plot(exercise: str, plot: str = "") -> str:
    """The fields to plot: ``plot`` when given, else the exercise's preset (``DEFAULT_PLOTS``)."""
    if plot.strip():
        return plot.strip()
    return DEFAULT_PLOTS.get(str(exercise).strip(), FALLBACK_PLOT)


def split_plot_text(text: str) -> list[str]:
    """One plot_topics argument per chart: ``text`` split at spaces (quotes group, as in a shell).

    Raises:
        SpecSyntaxError: unbalanced quotes, or nothing to plot.
    """
    try:
        arguments = shlex.split(text)
    except ValueError as exc:
        raise SpecSyntaxError(f"'{text}': {exc}") from None
    if not arguments:
        raise SpecSyntaxError("no field given: e.g. /ur5/contact_force/wrench/force/x:y:z")
    return arguments


class Decimator:
    """Keeps a sample when it is at least ``1 / rate`` s of ROS time after the last one kept.

    A sample older than the last one kept (time went back: the simulator was
    restarted, a bag looped) restarts the decimation at that sample.
    """

    def __init__(self, rate: float = POINTS_PER_SECOND) -> None:
        if not rate > 0.0:
            raise ValueError(f"decimation rate must be > 0 samples/s, got {rate!r}")
        self.period = 1.0 / rate
        self._last: float | None = None

    def keep(self, t: float) -> bool:
        """Whether the sample at ``t`` (s) is kept."""
        if self._last is None or t >= self._last + self.period or t < self._last:
            self._last = t
            return True
        return False


class BurstPacer:
    """Holds a subscriber's receiving thread for ``hold`` s after each message that does not follow another at once.

    rospy reads every message pending on a connection in one go and calls the
    callback for each, back to back (within ``burst_gap`` s). Holding the
    thread after the first message of a quiet spell lets the next ones pile up
    in the socket (a few kB), so the thread wakes about once per ``hold``
    whatever the topic's rate; with a large ``queue_size`` no message is lost,
    and a decimation on the messages' own stamps does not depend on the load.
    """

    def __init__(self, hold: float, burst_gap: float = 1.5e-4,
                 sleep: Callable[[float], None] = time.sleep, clock: Callable[[], float] = time.monotonic) -> None:
        self.hold = hold
        self._gap = burst_gap
        self._sleep = sleep
        self._clock = clock
        self._returned = -math.inf

    def pace(self) -> None:
        """Call at the end of each callback."""
        if self._clock() - self._returned > self._gap:
            self._sleep(self.hold)
        self._returned = self._clock()


class SampleBuffer:
    """Decimated samples of the fields of one topic, waiting to be sent (thread-safe).

    ``add`` is called from the subscriber's thread, ``take`` from the sender's.
    """

    def __init__(self, specs: Sequence[str], rate: float = POINTS_PER_SECOND) -> None:
        self.specs = list(specs)
        self._decimator = Decimator(rate)
        self._lock = threading.Lock()
        self._times: list[float] = []
        self._values: list[tuple[float, ...]] = []

    def wants(self, t: float) -> bool:
        """Whether a sample at ``t`` would be kept (call ``add`` right after when it is)."""
        with self._lock:
            return self._decimator.keep(t)

    def add(self, t: float, values: Sequence[float]) -> None:
        """Append one sample: time ``t`` (s) and one value per spec."""
        with self._lock:
            self._times.append(float(t))
            self._values.append(tuple(float(v) for v in values))

    def take(self) -> dict[str, list[list[float | None]]]:
        """spec -> [times, values] of the samples since the last take (non-finite values as None)."""
        with self._lock:
            times, values = self._times, self._values
            self._times, self._values = [], []
        if not times:
            return {}
        return {spec: [times, [_json_number(v[i]) for v in values]] for i, spec in enumerate(self.specs)}


def _json_number(value: float) -> float | None:
    return value if math.isfinite(value) else None


class ControlError(ValueError):
    """A control request refused before it reaches the simulator (the message says why)."""


@dataclass(frozen=True)
class ControlRequest:
    """A checked control request from the page.

    Attributes:
        action: one of ``CONTROL_ACTIONS``.
        force: push force in world axes, N (``push``).
        duration: push duration, s of simulated time (``push``).
        mass: payload at the tool, kg (``payload``).
    """

    action: str
    force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    duration: float = 0.0
    mass: float = 0.0

    @classmethod
    def parse(cls, body: Mapping[str, Any]) -> "ControlRequest":
        """The request in a page's JSON body; ControlError names what is wrong."""
        action = body.get("action")
        if action not in CONTROL_ACTIONS:
            raise ControlError(f"unknown control {action!r}: one of {', '.join(CONTROL_ACTIONS)}")
        if action == "push":
            force = body.get("force")
            if not isinstance(force, (list, tuple)) or len(force) != 3:
                raise ControlError(f"push force must be 3 numbers (N, world x y z), got {force!r}")
            values = tuple(_number(f, "push force component (N)") for f in force)
            if math.sqrt(sum(f * f for f in values)) > MAX_PUSH_FORCE:
                raise ControlError(f"push force {values} N is stronger than {MAX_PUSH_FORCE:g} N")
            duration = _number(body.get("duration"), "push duration (s)")
            if not 0.0 < duration <= MAX_PUSH_DURATION:
                raise ControlError(f"push duration must be in (0, {MAX_PUSH_DURATION:g}] s, got {duration:g}")
            return cls(action, force=values, duration=duration)  # type: ignore[arg-type]
        if action == "payload":
            mass = _number(body.get("mass"), "payload mass (kg)")
            if not 0.0 <= mass <= MAX_PAYLOAD_MASS:
                raise ControlError(f"payload mass must be in [0, {MAX_PAYLOAD_MASS:g}] kg, got {mass:g}")
            return cls(action, mass=mass)
        return cls(action)


def _number(value: Any, what: str) -> float:
    if isinstance(value, bool):
        raise ControlError(f"{what} must be a number, got {value!r}")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ControlError(f"{what} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise ControlError(f"{what} must be finite, got {value!r}")
    return number


class OriginError(PermissionError):
    """A request that does not come from the console's own page (cross-site, or a foreign Host name)."""


def check_same_origin(host: str | None, origin: str | None) -> None:
    """Accept only a request sent by the console page itself; OriginError otherwise.

    ``host``: the request's Host header; it must name the loopback
    (``127.0.0.1``, ``localhost``, ``[::1]``, any port), which also defeats
    DNS rebinding. ``origin``: the Origin header, which browsers send with
    every POST and websocket; it must be ``http://<host>``. A request without
    Origin (not from a browser page, or a very old browser) is refused too.
    """
    if not host:
        raise OriginError("refused: no Host header")
    name = urlsplit(f"//{host}").hostname or ""
    bracketed = f"[{name}]" if ":" in name else name
    if bracketed not in LOOPBACK_HOSTS:
        raise OriginError(f"refused: Host {host!r} is not this machine's loopback address (127.0.0.1)")
    if not origin:
        raise OriginError("refused: no Origin header (control requests come from the console page only)")
    if origin.rstrip("/").lower() != f"http://{host}".lower():
        raise OriginError(f"refused: request from another origin ({origin}); the console accepts only http://{host}")
