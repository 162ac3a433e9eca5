"""Core of ``plot_topics``: rqt_plot's field syntax, numbers out of ROS messages, the recorded series, CSV.

No rospy here: the functions work on genpy message classes and instances
(what rospy, rosbag and ``genpy.dynamic`` produce), so they are unit-tested
without a master. The ROS shell (``robot_control/scripts/plot_topics``) finds
the topics and their classes (master or bag) and feeds the messages in.

Field syntax (rqt_plot's):

- ``/topic/field/sub``: a numeric field of a message, e.g. ``/ur5/contact_force/wrench/force/z``;
- ``field[N]``: element N of an array, anywhere in the path, e.g. ``/ur5/joint_states/position[0]``,
  ``/vis/markers[0]/pose/position/x``;
- ``/a/x,/b/y``: several fields in one argument (they share one subplot);
- ``/foo/pos:vel``: several fields with the same prefix, ``/foo/pos`` and ``/foo/vel``, e.g.
  ``/ur5/contact_force/wrench/force/x:y:z``.

Each command-line argument is one subplot. Times are in seconds of ROS time
(simulated time under ``/use_sim_time``): ``header.stamp`` when the message
has a header with a non-zero stamp, else the time it was received (live) or
recorded (bag).
"""

from __future__ import annotations

import csv
import difflib
import math
import re
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from .errors import TopicPlotError

#: ROS primitive types that are plotted as numbers.
NUMERIC_TYPES = frozenset(
    {
        "bool",
        "byte",
        "char",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "float32",
        "float64",
    }
)
#: ROS primitive types that are plotted as seconds (``to_sec()``).
TIME_TYPES = frozenset({"time", "duration"})
#: Other primitive types (never plottable).
OTHER_PRIMITIVES = frozenset({"string"})

_NAME = r"[A-Za-z_][A-Za-z0-9_]*"
_STEP = re.compile(rf"^(?P<name>{_NAME})(?:\[(?P<index>\d+)\])?$")
_TYPE = re.compile(r"^(?P<base>[^\[\]]+)(?P<array>\[(?P<size>\d*)\])?$")

TypeLookup = Callable[[str], "type | None"]


class PlotSpecError(TopicPlotError, ValueError):
    """A field specification that cannot be plotted; the message names the topic or field."""


class SpecSyntaxError(PlotSpecError):
    """A field specification that does not follow rqt_plot's syntax."""


class UnknownTopicError(PlotSpecError):
    """No topic of the source (master or bag) matches the specification."""


class UnknownFieldError(PlotSpecError):
    """The message type of the topic has no such field (or no such array element)."""


class NonNumericFieldError(PlotSpecError):
    """The field exists but is not a number (a string, a whole message, a whole array)."""


# ---------------------------------------------------------------- syntax


def expand_argument(argument: str, namespace: str = "/") -> list[str]:
    """The full field paths of one command-line argument, in order.

    ``'/a/x,/b/y'`` gives ``['/a/x', '/b/y']``; ``'/foo/pos:vel'`` gives
    ``['/foo/pos', '/foo/vel']`` (rqt_plot's rules: the part before the first
    ``:`` is a full path; each further name replaces its last component). A
    path without a leading ``/`` is relative to ``namespace``.

    Raises:
        SpecSyntaxError: an empty argument, an empty name, or a path with no field.
    """
    paths: list[str] = []
    for item in argument.split(","):
        item = item.strip()
        if not item:
            continue
        names = item.split(":")
        base = _absolute(names[0], namespace, argument)
        if len(names) > 1:
            prefix = base[: base.rfind("/")]
            if not prefix or any(not name for name in names[1:]):
                raise SpecSyntaxError(f"'{item}': write /topic/field:other_field (rqt_plot's shorthand)")
            paths.append(base)
            paths.extend(f"{prefix}/{name}" for name in names[1:])
        else:
            paths.append(base)
    if not paths:
        raise SpecSyntaxError(f"'{argument}': no field given")
    for path in paths:
        check_path_syntax(path)
    return paths


def parse_arguments(arguments: Sequence[str], namespace: str = "/") -> list[list[str]]:
    """One group of full field paths per argument (a group is one subplot)."""
    if not arguments:
        raise SpecSyntaxError("no field given: e.g. /ur5/contact_force/wrench/force/x:y:z")
    return [expand_argument(argument, namespace) for argument in arguments]


def _absolute(path: str, namespace: str, argument: str) -> str:
    if not path:
        raise SpecSyntaxError(f"'{argument}': empty field name")
    if path.startswith("/"):
        return path
    return namespace.rstrip("/") + "/" + path


def check_path_syntax(path: str) -> None:
    """Raise SpecSyntaxError unless ``path`` is ``/name[/name...]`` with optional ``[N]`` indices."""
    parts = path[1:].split("/") if path.startswith("/") else []
    if not parts or any(_STEP.match(part) is None for part in parts):
        raise SpecSyntaxError(f"'{path}' is not a field path: write /topic/field/sub or /topic/array[N]/sub")


@dataclass(frozen=True)
class Step:
    """One component of a field path: an attribute name and an optional array index."""

    name: str
    index: int | None = None

    def __str__(self) -> str:
        return self.name if self.index is None else f"{self.name}[{self.index}]"


def parse_field_path(field_path: str) -> tuple[Step, ...]:
    """``'wrench/force/x'`` -> (Step('wrench'), Step('force'), Step('x')); ``'position[0]'`` -> (Step('position', 0),).

    Raises:
        SpecSyntaxError: an empty path or a malformed component.
    """
    if not field_path:
        raise SpecSyntaxError("empty field path")
    steps = []
    for part in field_path.split("/"):
        match = _STEP.match(part)
        if match is None:
            raise SpecSyntaxError(f"'{field_path}': '{part}' is not a field name (name or name[N])")
        index = match.group("index")
        steps.append(Step(match.group("name"), None if index is None else int(index)))
    return tuple(steps)


def split_topic(path: str, topics: Iterable[str], source: str = "published topics") -> tuple[str, str]:
    """The topic and the field path of a full path: the longest topic that is a prefix at a ``/``.

    ``split_topic('/ur5/contact_force/wrench/force/x', ['/ur5/contact_force'])``
    is ``('/ur5/contact_force', 'wrench/force/x')``.

    Raises:
        UnknownTopicError: no topic of ``topics`` matches (the message names the
            closest topics and ``source``).
    """
    names = sorted(set(topics), key=len, reverse=True)
    for topic in names:
        if path == topic or path.startswith(topic.rstrip("/") + "/"):
            return topic, path[len(topic) :].lstrip("/")
    raise UnknownTopicError(f"no topic for '{path}' among the {source}{_suggestion(path, names)}")


def _suggestion(path: str, topics: Sequence[str]) -> str:
    candidates = []
    parts = path.split("/")
    for end in range(len(parts), 1, -1):
        candidates += difflib.get_close_matches("/".join(parts[:end]), topics, n=3, cutoff=0.6)
    unique = list(dict.fromkeys(candidates))[:3]
    if unique:
        return f" (did you mean {', '.join(unique)}?)"
    if topics:
        return f" (there: {', '.join(sorted(topics)[:12])}{', ...' if len(topics) > 12 else ''})"
    return " (there are none)"


# ---------------------------------------------------------------- resolution against message classes


@dataclass(frozen=True)
class Field:
    """A resolved numeric field: where it is in the message and how to read it.

    Attributes:
        spec: the full path as plotted and written in the CSV, e.g. ``/ur5/joint_states/position[0]``.
        topic: the topic, e.g. ``/ur5/joint_states``.
        steps: the path inside the message.
        ros_type: the ROS type of the value (``float64``, ``time``, ...).
    """

    spec: str
    topic: str
    steps: tuple[Step, ...]
    ros_type: str

    @property
    def is_time(self) -> bool:
        return self.ros_type in TIME_TYPES


def _parse_type(slot_type: str) -> tuple[str, bool, int | None]:
    """``'float64[36]'`` -> ('float64', True, 36); ``'geometry_msgs/Vector3'`` -> (..., False, None)."""
    match = _TYPE.match(slot_type)
    if match is None:
        raise ValueError(f"malformed ROS type '{slot_type}'")
    size = match.group("size")
    return match.group("base"), match.group("array") is not None, int(size) if size else None


def _full_type(base: str) -> str:
    return "std_msgs/Header" if base == "Header" else base


def _fields_of(message_class: Any) -> dict[str, str]:  # a genpy message class (untyped)
    return dict(zip(message_class.__slots__, message_class._slot_types))


def _type_name(message_class: type) -> str:
    return getattr(message_class, "_type", message_class.__name__)


def resolve_field(topic: str, field_path: str, message_class: type, type_lookup: TypeLookup) -> Field:
    """Check that ``field_path`` names a number in messages of ``message_class`` and describe it.

    Args:
        topic: the topic (for the messages).
        field_path: the path inside the message, e.g. ``wrench/force/x``.
        message_class: the genpy class of the topic's messages.
        type_lookup: ROS type name -> genpy class (or None) for nested messages.

    Raises:
        UnknownFieldError: no such field, or an index on something that is not an array.
        NonNumericFieldError: a string, a message or an array where a number is needed.
    """
    spec = f"{topic.rstrip('/')}/{field_path}" if field_path else topic
    if not field_path:
        raise NonNumericFieldError(
            f"{topic} is a {_type_name(message_class)} message, not a number: name one of its fields, "
            f"e.g. {topic.rstrip('/')}/{_example_path(message_class, type_lookup)}"
        )
    steps = parse_field_path(field_path)
    current = message_class
    done: list[str] = []
    for position, step in enumerate(steps):
        fields = _fields_of(current)
        where = f"{topic}/{'/'.join(done)}" if done else topic
        if step.name not in fields:
            raise UnknownFieldError(
                f"field '{step.name}' of '{spec}' does not exist in {_type_name(current)} ({where}); "
                f"its fields: {', '.join(fields) or 'none'}"
            )
        base, is_array, _size = _parse_type(fields[step.name])
        base = _full_type(base)
        last = position == len(steps) - 1
        here = "/".join(done + [step.name])
        if step.index is not None and not is_array:
            raise UnknownFieldError(f"'{spec}': {here} is a {fields[step.name]}, not an array: drop the [{step.index}]")
        if is_array and step.index is None:
            rest = (
                ""
                if last or base in NUMERIC_TYPES | TIME_TYPES | OTHER_PRIMITIVES
                else "/" + "/".join(map(str, steps[position + 1 :]))
            )
            raise NonNumericFieldError(
                f"'{spec}': {here} is an array ({fields[step.name]}), not a number: pick an element, "
                f"e.g. {topic.rstrip('/')}/{here}[0]{rest}"
            )
        done.append(str(step))
        if base in NUMERIC_TYPES or base in TIME_TYPES or base in OTHER_PRIMITIVES:
            if not last:
                raise UnknownFieldError(f"'{spec}': {here} is a {base}, it has no field '{steps[position + 1]}'")
            if base in OTHER_PRIMITIVES:
                raise NonNumericFieldError(f"'{spec}' is a {base}, not a number")
            return Field(spec=spec, topic=topic, steps=steps, ros_type=base)
        nested = type_lookup(base)
        if nested is None:
            raise UnknownFieldError(f"'{spec}': message type {base} of {here} is unknown here")
        if last:
            raise NonNumericFieldError(
                f"'{spec}' is a {base} message, not a number: name one of its fields, "
                f"e.g. {spec}/{_example_path(nested, type_lookup)}"
            )
        current = nested
    raise AssertionError("unreachable: the loop returns or raises on the last step")


def _example_path(message_class: type, type_lookup: TypeLookup, depth: int = 0) -> str:
    """The first numeric field path of a message class (for error messages), e.g. ``wrench/force/x``."""
    for name, slot_type in _fields_of(message_class).items():
        base, is_array, _ = _parse_type(slot_type)
        base = _full_type(base)
        label = f"{name}[0]" if is_array else name
        if base in NUMERIC_TYPES:
            return label
        nested = None if base in TIME_TYPES | OTHER_PRIMITIVES or depth > 4 else type_lookup(base)
        if nested is not None and name != "header":
            inner = _example_path(nested, type_lookup, depth + 1)
            if inner:
                return f"{label}/{inner}"
    return ""


def resolve_groups(
    groups: Sequence[Sequence[str]],
    topics: Iterable[str],
    class_of: Callable[[str], type],
    type_lookup: TypeLookup,
    source: str = "published topics",
) -> list[list[Field]]:
    """Resolve every full path of ``groups`` (from ``parse_arguments``) to a Field.

    Args:
        groups: the paths, one group per subplot.
        topics: the topics that exist (published, or in the bag).
        class_of: topic -> genpy class of its messages.
        type_lookup: ROS type name -> genpy class, for nested messages.
        source: what ``topics`` are, for the error messages.

    Raises:
        PlotSpecError: the first path that cannot be plotted.
    """
    topic_names = list(topics)
    resolved = []
    for group in groups:
        fields = []
        for path in group:
            topic, field_path = split_topic(path, topic_names, source)
            fields.append(resolve_field(topic, field_path, class_of(topic), type_lookup))
        resolved.append(fields)
    return resolved


# ---------------------------------------------------------------- extraction


class ExtractionError(TopicPlotError, LookupError):
    """A message does not hold a resolved field (an array element past its end)."""


def extract(message: Any, target: Field) -> float:
    """The value of ``target`` in ``message`` as a float (times and durations in s, booleans 0/1).

    Raises:
        ExtractionError: an index past the end of the message's array.
    """
    value = message
    for step in target.steps:
        value = getattr(value, step.name)
        if step.index is not None:
            if step.index >= len(value):
                raise ExtractionError(
                    f"'{target.spec}': {step.name} has {len(value)} element(s) in this message, no [{step.index}]"
                )
            value = value[step.index]
    if target.is_time:
        return float(value.to_sec())
    return float(value)


def has_header(message_class: type) -> bool:
    """Whether messages of this class start with a std_msgs/Header (genpy's ``_has_header``)."""
    return bool(getattr(message_class, "_has_header", False))


def message_time(message: Any, received: float) -> float:
    """Time of a message, s: its ``header.stamp`` when it has a header with a non-zero stamp, else ``received``."""
    if has_header(type(message)):
        stamp = message.header.stamp
        if stamp.secs or stamp.nsecs:
            return float(stamp.to_sec())
    return float(received)


# ---------------------------------------------------------------- recorded series


@dataclass
class TopicSeries:
    """The samples of the fields of one topic: one time and one value per field for each message."""

    topic: str
    fields: list[Field]
    stamped: bool
    times: list[float] = field(default_factory=list)
    values: list[tuple[float, ...]] = field(default_factory=list)

    def add(self, message: Any, received: float) -> None:
        """Append the fields of ``message`` (received at ``received`` s of ROS time)."""
        sample = tuple(extract(message, target) for target in self.fields)
        self.times.append(message_time(message, received))
        self.values.append(sample)


class Recording:
    """What ``plot_topics`` recorded: fields grouped by subplot, samples grouped by topic. Thread-safe.

    Args:
        groups: resolved fields, one list per subplot.
        classes: topic -> genpy class (to know which topics have a header).
    """

    def __init__(self, groups: Sequence[Sequence[Field]], classes: dict[str, type]) -> None:
        self.groups = [list(group) for group in groups]
        self._lock = threading.Lock()
        self.series: dict[str, TopicSeries] = {}
        for target in self.fields:
            if target.topic not in self.series:
                self.series[target.topic] = TopicSeries(target.topic, [], has_header(classes[target.topic]))
            if target.spec not in (f.spec for f in self.series[target.topic].fields):
                self.series[target.topic].fields.append(target)

    @property
    def fields(self) -> list[Field]:
        """Every field once, in the order given."""
        unique: dict[str, Field] = {}
        for group in self.groups:
            for target in group:
                unique.setdefault(target.spec, target)
        return list(unique.values())

    @property
    def topics(self) -> list[str]:
        return list(self.series)

    def add(self, topic: str, message: Any, received: float) -> None:
        """Record one message of ``topic`` received at ``received`` s (ROS time)."""
        series = self.series[topic]
        with self._lock:
            series.add(message, received)

    def counts(self) -> dict[str, int]:
        """Messages recorded per topic."""
        with self._lock:
            return {topic: len(series.times) for topic, series in self.series.items()}

    def data(self, spec: str) -> tuple[np.ndarray, np.ndarray]:
        """Times (s) and values of one field, sorted by time."""
        for series in self.series.values():
            for column, target in enumerate(series.fields):
                if target.spec == spec:
                    with self._lock:
                        t = np.array(series.times, dtype=float)
                        v = np.array([sample[column] for sample in series.values], dtype=float)
                    order = np.argsort(t, kind="stable")
                    return t[order], v[order]
        raise KeyError(f"'{spec}' is not a recorded field")

    def time_range(self) -> tuple[float, float] | None:
        """First and last time over every topic, s (None when nothing was recorded)."""
        with self._lock:
            stamps = [t for series in self.series.values() for t in series.times]
        return (min(stamps), max(stamps)) if stamps else None

    def rows(self) -> list[list[float | None]]:
        """CSV rows: time then one column per field; a message fills the columns of its topic's fields."""
        columns = {target.spec: i for i, target in enumerate(self.fields)}
        rows: list[tuple[float, int, list[float | None]]] = []
        with self._lock:
            for order, series in enumerate(self.series.values()):
                for t, sample in zip(series.times, series.values):
                    row: list[float | None] = [None] * len(columns)
                    for target, value in zip(series.fields, sample):
                        row[columns[target.spec]] = value
                    rows.append((t, order, row))
        rows.sort(key=lambda item: (item[0], item[1]))
        return [[t, *row] for t, _, row in rows]

    def write_csv(self, path: Path) -> Path:
        """Write ``time`` and one column per field (empty where the row's topic does not hold it)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("w", newline="") as stream:
            writer = csv.writer(stream)
            writer.writerow(["time"] + [target.spec for target in self.fields])
            for row in self.rows():
                writer.writerow(["" if value is None else _format(value) for value in row])
        return path


def _format(value: float) -> str:
    if math.isnan(value):
        return "nan"
    return repr(float(value))


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    """Read a ``plot_topics`` CSV: the column names and the data (empty cells are NaN)."""
    with Path(path).open(newline="") as stream:
        reader = csv.reader(stream)
        header = next(reader)
        data = [[float(cell) if cell else math.nan for cell in row] for row in reader]
    return header, np.array(data, dtype=float).reshape(-1, len(header))
