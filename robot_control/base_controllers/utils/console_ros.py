"""The lab console's ROS side, in the web viewer node: plotted topics in, decimated samples out, controls.

``Console(link_url, robot_name, plot_text)`` connects to the console's web
server (``console_server.ConsoleHub``, ZeroMQ PAIR on 127.0.0.1) and:

* resolves the fields to plot with ``topic_plot`` (plot_topics' syntax,
  checks and error messages) against the published topics, and subscribes
  their topics raw (``rospy.AnyMsg``): the receiving thread is held for half
  a sample period after each burst of messages (``console.BurstPacer``), so
  rospy reads the socket in batches; a 1 kHz topic wakes the node about 120
  times a second. Every message's stamp is read from its bytes (no
  deserialisation); one sample per field per 1/``POINTS_PER_SECOND`` s of
  ROS time is kept (``console.Decimator``) and only those are deserialised:
  the samples do not depend on the machine's load, and the control loop
  never waits for any of it;
* sends those samples to the pages every ``FLUSH_PERIOD`` s of wall time;
* carries out the page's controls through the simulator's services
  (``SimulatorControls``), answering each with the simulator's own words or
  a refusal that says why (no simulator, driver mode, a refused value).

Times: ``header.stamp`` when the message has one (non-zero), else the newest
``/clock`` (subscribed only then, batched the same way).
"""
from __future__ import annotations

import json
import queue
import struct
import threading
import time
from typing import Any, Callable, Sequence

import rosgraph
import rosgraph.names
import roslib.message
import rospy
import zmq
from geometry_msgs.msg import Vector3
from std_srvs.srv import Empty, Trigger

from base_controllers.params import robot_params
from ros_impedance_controller.srv import ApplyBodyWrench, ApplyBodyWrenchRequest, SetModelConfiguration

from .console import POINTS_PER_SECOND, BurstPacer, ControlRequest, SampleBuffer, split_plot_text
from .topic_plot import (
    ExtractionError,
    Field,
    PlotSpecError,
    UnknownTopicError,
    extract,
    has_header,
    parse_arguments,
    resolve_groups,
)

#: Wall seconds between two sends of samples to the pages.
FLUSH_PERIOD = 0.1
#: Wall seconds the launch's preset waits for its topics (the lab starts after the viewer).
PRESET_WAIT = 60.0
#: Wall seconds a control waits for its service to exist.
SERVICE_WAIT = 2.0
#: Body the push acts on.
PUSH_BODY = "tool0"
#: Messages a subscription may hold between two reads (several seconds of a 1 kHz topic): none is dropped.
QUEUE_SIZE = 10_000
#: A std_msgs/Header at the start of a serialised message: seq, then the stamp (secs, nsecs).
_STAMP = struct.Struct("<4xII")


class SimClock:
    """The newest ``/clock`` time, s (None before the first), from a batched raw subscription."""

    def __init__(self, hold: float) -> None:
        self._pacer = BurstPacer(hold)
        self.now: float | None = None
        self._subscriber = rospy.Subscriber("/clock", rospy.AnyMsg, self._on_clock, queue_size=QUEUE_SIZE,
                                            tcp_nodelay=True)

    def _on_clock(self, raw: rospy.AnyMsg) -> None:
        secs, nsecs = struct.unpack_from("<II", raw._buff)
        self.now = secs + 1e-9 * nsecs
        self._pacer.pace()

    def close(self) -> None:
        self._subscriber.unregister()


class TopicTap:
    """The decimated samples of the plotted fields of one topic."""

    def __init__(self, topic: str, message_class: type, fields: Sequence[Field], clock: Callable[[], float | None],
                 rate: float = POINTS_PER_SECOND) -> None:
        """``clock``: the newest /clock time (s, None before one), for messages without a stamp."""
        self.topic = topic
        self._class = message_class
        self._fields = list(fields)
        self._clock = clock
        self._stamped = has_header(message_class)
        self._pacer = BurstPacer(0.5 / rate)
        self.buffer = SampleBuffer([f.spec for f in self._fields], rate)
        #: The first extraction problem (an index past the end of an array), then the tap stops.
        self.error: str | None = None
        self._closed = False
        self._subscriber = rospy.Subscriber(topic, rospy.AnyMsg, self._on_raw, queue_size=QUEUE_SIZE,
                                            tcp_nodelay=True)

    def _on_raw(self, raw: Any) -> None:
        if self._closed:
            return
        if self.error is None:
            self._sample(raw)
        self._pacer.pace()

    def _time(self, raw: Any) -> float | None:
        """ROS time of a message, s: its stamp (read from the bytes), else the newest /clock (None before one)."""
        if self._stamped:
            if isinstance(raw, self._class):
                stamp = raw.header.stamp.to_sec()
            else:
                secs, nsecs = _STAMP.unpack_from(raw._buff)
                stamp = secs + 1e-9 * nsecs
            if stamp > 0.0:
                return stamp
        return self._clock()

    def _sample(self, raw: Any) -> None:
        t = self._time(raw)
        if t is None or not self.buffer.wants(t):
            return
        # rospy shares one subscription per topic and node: where the viewer itself subscribes
        # the topic typed (/vis), the message comes deserialised.
        message = raw if isinstance(raw, self._class) else self._class().deserialize(raw._buff)
        try:
            values = [extract(message, target) for target in self._fields]
        except ExtractionError as exc:
            self.error = str(exc)
            return
        self.buffer.add(t, values)

    def close(self) -> None:
        self._closed = True
        self._subscriber.unregister()


class PlotFeed:
    """The fields plotted now and their taps (replaced whole by ``set``)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._taps: list[TopicTap] = []
        self._clock: SimClock | None = None
        self.groups: list[list[str]] = []
        self.text = ""
        self.error: str | None = None

    def resolve(self, text: str) -> tuple[list[list[Field]], dict[str, type]]:
        """The fields of ``text`` against the published topics, and the message class of each topic.

        Raises:
            PlotSpecError: what plot_topics says for the same fields.
        """
        groups = parse_arguments(split_plot_text(text), rosgraph.names.get_ros_namespace())
        published = dict(rosgraph.Master(rospy.get_name()).getPublishedTopics("/"))
        classes: dict[str, type] = {}

        def class_of(topic: str) -> type:
            if topic not in classes:
                classes[topic] = self._message_class(topic, published[topic])
            return classes[topic]

        return resolve_groups(groups, published, class_of, roslib.message.get_message_class), classes

    def _clock_now(self) -> float | None:
        """The newest /clock time (s): subscribed at the first message that needs it (no stamp)."""
        with self._lock:
            if self._clock is None:
                self._clock = SimClock(0.5 / POINTS_PER_SECOND)
            return self._clock.now

    @staticmethod
    def _message_class(topic: str, type_name: str) -> type:
        message_class = roslib.message.get_message_class(type_name)
        if message_class is None:
            raise PlotSpecError(f"message type {type_name} of {topic} is not installed here")
        return message_class

    def set(self, text: str, groups: list[list[Field]], classes: dict[str, type]) -> None:
        """Plot ``groups`` (resolved from ``text``; ``classes``: topic -> message class) from now on."""
        by_topic: dict[str, list[Field]] = {}
        for group in groups:
            for target in group:
                fields = by_topic.setdefault(target.topic, [])
                if target.spec not in (f.spec for f in fields):
                    fields.append(target)
        self.clear()
        taps = [TopicTap(topic, classes[topic], fields, self._clock_now) for topic, fields in by_topic.items()]
        with self._lock:
            self._taps = taps
            self.groups = [[f.spec for f in group] for group in groups]
            self.text, self.error = text, None

    def fail(self, text: str, error: str) -> None:
        """Nothing plotted: ``error`` says why."""
        self.clear()
        with self._lock:
            self.groups, self.text, self.error = [], text, error

    def clear(self) -> None:
        with self._lock:
            taps, clock = self._taps, self._clock
            self._taps, self._clock = [], None
        for tap in taps:
            tap.close()
        if clock is not None:
            clock.close()

    def take(self) -> tuple[dict[str, list], str | None]:
        """Samples since the last take (spec -> [times, values]) and a new tap error, if any."""
        with self._lock:
            taps = list(self._taps)
        series: dict[str, list] = {}
        error = None
        for tap in taps:
            series.update(tap.buffer.take())
            if tap.error is not None and error is None and tap.error != self.error:
                error = tap.error
        if error is not None:
            with self._lock:
                self.error = error
        return series, error

    def fields_message(self) -> dict[str, Any]:
        with self._lock:
            return {"type": "fields", "groups": self.groups, "plot": self.text, "error": self.error}


class SimulatorControls:
    """The page's controls as calls of the simulator's services (``<services>/*``, Gazebo's names)."""

    def __init__(self, robot_name: str, services: str = "/pybullet") -> None:
        self._robot = robot_name
        self._params = robot_params[robot_name]
        self._prefix = services.rstrip("/")

    def run(self, request: ControlRequest) -> tuple[bool, str]:
        """Carry out ``request``; (accepted, message for the page)."""
        try:
            return getattr(self, f"_{request.action}")(request)
        except rospy.ROSException as exc:
            return False, f"refused: {exc}"
        except rospy.ServiceException as exc:
            return False, f"refused: the simulator's service failed ({exc})"

    def _service(self, short_name: str, service_class: type) -> rospy.ServiceProxy:
        name = f"{self._prefix}/{short_name}"
        try:
            rospy.wait_for_service(name, timeout=SERVICE_WAIT)
        except rospy.ROSException:
            raise rospy.ROSException(
                f"no simulator offers {name} (it is not running: the run has ended, "
                "or the simulator runs in driver mode, where only the real robot's interface exists)") from None
        return rospy.ServiceProxy(name, service_class)

    def _push(self, request: ControlRequest) -> tuple[bool, str]:
        wrench = ApplyBodyWrenchRequest()
        wrench.body_name = PUSH_BODY
        wrench.reference_frame = "world"
        wrench.wrench.force = Vector3(*request.force)
        wrench.start_time = rospy.Time(0)
        wrench.duration = rospy.Duration.from_sec(request.duration)
        answer = self._service("apply_body_wrench", ApplyBodyWrench)(wrench)
        what = f"push ({', '.join(f'{f:g}' for f in request.force)}) N on {PUSH_BODY}, world axes, {request.duration:g} s"
        if not answer.success:
            return False, f"refused: {what}: {answer.status_message}"
        return True, f"{what}: {answer.status_message}"

    def _payload(self, request: ControlRequest) -> tuple[bool, str]:
        service = self._service("set_payload_mass", Trigger)
        name = f"/{self._robot}/ros_impedance_controller/payload_mass"
        previous = rospy.get_param(name, 0.0)
        rospy.set_param(name, float(request.mass))
        answer = service()
        if not answer.success:
            rospy.set_param(name, previous)
            return False, f"refused: payload {request.mass:g} kg: {answer.message}"
        return True, answer.message

    def _pause(self, _request: ControlRequest) -> tuple[bool, str]:
        self._service("pause_physics", Empty)()
        return True, "physics paused (the lab waits: lockstep)"

    def _resume(self, _request: ControlRequest) -> tuple[bool, str]:
        self._service("unpause_physics", Empty)()
        return True, "physics running"

    def _home(self, _request: ControlRequest) -> tuple[bool, str]:
        names = list(self._params["joint_names"])
        q0 = [float(q) for q in self._params["q_0"]]
        answer = self._service("set_model_configuration", SetModelConfiguration)(names, q0)
        if not answer.success:
            return False, f"refused: arm to q0: {answer.status_message}"
        return True, f"arm put at q0 = [{', '.join(f'{q:g}' for q in q0)}] rad: {answer.status_message}"


class Console:
    """The link to the console's web server: one thread owns the socket, one carries out requests."""

    def __init__(self, link_url: str, robot_name: str, plot_text: str) -> None:
        self._socket = zmq.Context.instance().socket(zmq.PAIR)
        self._socket.setsockopt(zmq.LINGER, 0)
        self._socket.connect(link_url)
        self._feed = PlotFeed()
        self._controls = SimulatorControls(robot_name)
        self._requests: queue.Queue = queue.Queue()
        self._outgoing: queue.Queue = queue.Queue()
        self._stop = threading.Event()
        self._threads = [threading.Thread(target=self._link, name="console_link", daemon=True),
                         threading.Thread(target=self._work, name="console_work", daemon=True)]
        self._requests.put({"action": "preset", "fields": plot_text})
        for thread in self._threads:
            thread.start()

    def close(self) -> None:
        self._stop.set()
        self._requests.put(None)
        for thread in self._threads:
            thread.join(2.0)
        self._feed.clear()
        self._socket.close(linger=0)

    def _send(self, message: dict[str, Any]) -> None:
        self._outgoing.put(message)

    def _link(self) -> None:
        """Socket owner: requests in, replies and samples out."""
        next_flush = time.monotonic()
        while not self._stop.is_set():
            if self._socket.poll(int(1000 * FLUSH_PERIOD / 2), zmq.POLLIN):
                try:
                    self._requests.put(json.loads(self._socket.recv()))
                except ValueError as exc:
                    rospy.logwarn(f"lab console: malformed request ignored ({exc})")
            while not self._outgoing.empty():
                self._socket.send(json.dumps(self._outgoing.get()).encode())
            if time.monotonic() >= next_flush:
                next_flush = time.monotonic() + FLUSH_PERIOD
                series, error = self._feed.take()
                if series:
                    self._socket.send(json.dumps({"broadcast": {"type": "data", "series": series}}).encode())
                if error is not None:
                    self._socket.send(json.dumps({"broadcast": self._feed.fields_message()}).encode())

    def _work(self) -> None:
        """Carry out requests one at a time (a service call may take a moment)."""
        while not self._stop.is_set():
            request = self._requests.get()
            if request is None:
                return
            action = request.get("action")
            if action == "preset":
                self._preset(str(request.get("fields", "")))
            elif action == "plot":
                ok, message = self._plot(str(request.get("fields", "")))
                self._send({"reply": request["id"], "ok": ok, "message": message})
            elif action == "control":
                ok, message = self._controls.run(ControlRequest(**{**request["control"],
                                                                   "force": tuple(request["control"]["force"])}))
                log = rospy.loginfo if ok else rospy.logwarn
                log(f"lab console: {message}")
                self._send({"reply": request["id"], "ok": ok, "message": message})

    def _plot(self, text: str) -> tuple[bool, str]:
        """Plot ``text`` now (a page's request): refused as plot_topics refuses it, the old plot kept."""
        try:
            groups, classes = self._feed.resolve(text)
        except PlotSpecError as exc:
            return False, str(exc)
        self._feed.set(text, groups, classes)
        self._send({"broadcast": self._feed.fields_message()})
        return True, f"plotting {', '.join(f.spec for group in groups for f in group)}"

    def _preset(self, text: str) -> None:
        """The launch's fields: wait up to PRESET_WAIT s for their topics (the lab starts after the viewer)."""
        deadline = time.monotonic() + PRESET_WAIT
        while not self._stop.is_set():
            try:
                groups, classes = self._feed.resolve(text)
            except UnknownTopicError as exc:
                if time.monotonic() < deadline:
                    time.sleep(0.5)
                    continue
                self._feed.fail(text, str(exc))
            except PlotSpecError as exc:
                self._feed.fail(text, str(exc))
            else:
                self._feed.set(text, groups, classes)
                rospy.loginfo(f"lab console: plotting {', '.join(f.spec for group in groups for f in group)}")
            self._send({"broadcast": self._feed.fields_message()})
            return
