"""The rospy-free core of plot_topics: rqt_plot's field syntax, resolution, extraction, series, CSV and figure."""

from __future__ import annotations

import genpy
import genpy.dynamic
import numpy as np
import pytest
import roslib.message
from geometry_msgs.msg import Pose, WrenchStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64, Header
from visualization_msgs.msg import Marker, MarkerArray

from topic_plot.core import (
    ExtractionError,
    NonNumericFieldError,
    Recording,
    SpecSyntaxError,
    Step,
    UnknownFieldError,
    UnknownTopicError,
    expand_argument,
    extract,
    message_time,
    parse_arguments,
    parse_field_path,
    read_csv,
    resolve_field,
    resolve_groups,
    split_topic,
)
from topic_plot.figure import TopicFigure

LOOKUP = roslib.message.get_message_class
TOPICS = {
    "/ur5/contact_force": WrenchStamped,
    "/ur5/joint_states": JointState,
    "/ur5/ee_pose": Pose,
    "/ur5/payload_estimate": Float64,
    "/vis": MarkerArray,
}


def _resolve(path: str):
    topic, field_path = split_topic(path, TOPICS)
    return resolve_field(topic, field_path, TOPICS[topic], LOOKUP)


def _wrench(t: float, force: tuple[float, float, float]) -> WrenchStamped:
    msg = WrenchStamped(header=Header(stamp=genpy.Time.from_sec(t), frame_id="world"))
    msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = force
    return msg


def _joints(t: float, q: list[float]) -> JointState:
    return JointState(header=Header(stamp=genpy.Time.from_sec(t)), name=[f"j{i}" for i in range(len(q))], position=q)


# ---------------------------------------------------------------- syntax


@pytest.mark.parametrize(
    ("argument", "expected"),
    [
        ("/ur5/contact_force/wrench/force/z", ["/ur5/contact_force/wrench/force/z"]),
        ("/ur5/joint_states/position[0]", ["/ur5/joint_states/position[0]"]),
        ("/a/x,/b/y", ["/a/x", "/b/y"]),
        ("/a/x,,/b/y,", ["/a/x", "/b/y"]),
        ("/foo/pos:vel", ["/foo/pos", "/foo/vel"]),
        (
            "/ur5/contact_force/wrench/force/x:y:z",
            [
                "/ur5/contact_force/wrench/force/x",
                "/ur5/contact_force/wrench/force/y",
                "/ur5/contact_force/wrench/force/z",
            ],
        ),
        (
            "/ur5/joint_states/position[0]:position[5]",
            ["/ur5/joint_states/position[0]", "/ur5/joint_states/position[5]"],
        ),
        ("/a/p/x:y,/b/q[2]/z", ["/a/p/x", "/a/p/y", "/b/q[2]/z"]),
        ("/vis/markers[1]/pose/position/x", ["/vis/markers[1]/pose/position/x"]),
    ],
)
def test_expand_argument_follows_rqt_plot(argument: str, expected: list[str]) -> None:
    assert expand_argument(argument) == expected


def test_relative_names_are_resolved_in_the_namespace() -> None:
    assert expand_argument("contact_force/wrench/force/x:y", "/ur5") == [
        "/ur5/contact_force/wrench/force/x",
        "/ur5/contact_force/wrench/force/y",
    ]
    assert expand_argument("a/x") == ["/a/x"]


@pytest.mark.parametrize(
    "argument", ["", ",", "/a//x", "/a/x[", "/a/x[-1]", "/a/x[1]y", "/a/1x", "/a:b", "/a/x:", "/a/x::y", "/a/x y"]
)
def test_bad_syntax_is_refused_naming_the_argument(argument: str) -> None:
    with pytest.raises(SpecSyntaxError) as error:
        expand_argument(argument)
    assert argument.split(",")[0] in str(error.value) or argument in ("", ",")


def test_parse_arguments_gives_one_group_per_argument() -> None:
    assert parse_arguments(["/a/x:y", "/b/z,/c/w"]) == [["/a/x", "/a/y"], ["/b/z", "/c/w"]]
    with pytest.raises(SpecSyntaxError):
        parse_arguments([])


def test_parse_field_path_steps_and_indices() -> None:
    assert parse_field_path("wrench/force/x") == (Step("wrench"), Step("force"), Step("x"))
    assert parse_field_path("markers[12]/pose/position/x") == (
        Step("markers", 12),
        Step("pose"),
        Step("position"),
        Step("x"),
    )
    assert str(Step("position", 3)) == "position[3]"
    with pytest.raises(SpecSyntaxError, match="x\\[a\\]"):
        parse_field_path("x[a]")
    with pytest.raises(SpecSyntaxError):
        parse_field_path("")


def test_split_topic_takes_the_longest_topic_prefix() -> None:
    topics = ["/ur5", "/ur5/contact_force", "/ur5/contact"]
    assert split_topic("/ur5/contact_force/wrench/force/x", topics) == ("/ur5/contact_force", "wrench/force/x")
    assert split_topic("/ur5/contact/x", topics) == ("/ur5/contact", "x")
    assert split_topic("/ur5/joint_states/position[0]", topics) == ("/ur5", "joint_states/position[0]")
    assert split_topic("/ur5/contact_force", topics) == ("/ur5/contact_force", "")


def test_unknown_topic_names_the_path_and_suggests() -> None:
    with pytest.raises(UnknownTopicError) as error:
        split_topic("/ur5/contact_forc/wrench/force/x", TOPICS, "topics of L8.bag")
    text = str(error.value)
    assert "/ur5/contact_forc/wrench/force/x" in text and "topics of L8.bag" in text
    assert "did you mean /ur5/contact_force" in text
    with pytest.raises(UnknownTopicError, match="there are none"):
        split_topic("/a/x", [])


# ---------------------------------------------------------------- resolution


def test_resolve_nested_array_and_time_fields() -> None:
    force = _resolve("/ur5/contact_force/wrench/force/z")
    assert force.topic == "/ur5/contact_force" and force.ros_type == "float64"
    assert force.steps == (Step("wrench"), Step("force"), Step("z"))
    joint = _resolve("/ur5/joint_states/position[0]")
    assert joint.steps == (Step("position", 0),) and joint.spec == "/ur5/joint_states/position[0]"
    marker = _resolve("/vis/markers[1]/pose/position/x")
    assert marker.steps[0] == Step("markers", 1) and marker.ros_type == "float64"
    stamp = _resolve("/ur5/contact_force/header/stamp")
    assert stamp.is_time and not force.is_time
    assert _resolve("/vis/markers[0]/id").ros_type == "int32"
    assert _resolve("/vis/markers[0]/color/a").ros_type == "float32"


@pytest.mark.parametrize(
    ("path", "error", "named"),
    [
        ("/ur5/contact_force/wrench/forse/x", UnknownFieldError, ["forse", "force, torque", "geometry_msgs/Wrench"]),
        ("/ur5/joint_states/positions[0]", UnknownFieldError, ["positions", "sensor_msgs/JointState"]),
        ("/ur5/ee_pose/position[0]", UnknownFieldError, ["position", "not an array"]),
        ("/ur5/joint_states/position[0]/x", UnknownFieldError, ["float64", "x"]),
        ("/ur5/contact_force/header/frame_id", NonNumericFieldError, ["/ur5/contact_force/header/frame_id", "string"]),
        ("/ur5/joint_states/name[0]", NonNumericFieldError, ["name[0]", "string"]),
        ("/ur5/contact_force/wrench/force", NonNumericFieldError, ["geometry_msgs/Vector3", "wrench/force/x"]),
        ("/ur5/joint_states/position", NonNumericFieldError, ["array", "position[0]"]),
        ("/vis/markers/pose/position/x", NonNumericFieldError, ["markers[0]/pose/position/x"]),
        ("/ur5/payload_estimate", NonNumericFieldError, ["std_msgs/Float64", "/ur5/payload_estimate/data"]),
        ("/ur5/ee_pose", NonNumericFieldError, ["/ur5/ee_pose/position/x"]),
    ],
)
def test_bad_fields_are_refused_naming_them(path: str, error: type, named: list[str]) -> None:
    with pytest.raises(error) as raised:
        _resolve(path)
    for text in named:
        assert text in str(raised.value), raised.value


def test_resolve_groups_keeps_the_layout() -> None:
    groups = parse_arguments(
        ["/ur5/contact_force/wrench/force/x:y:z", "/ur5/joint_states/position[0],/ur5/payload_estimate/data"]
    )
    resolved = resolve_groups(groups, TOPICS, TOPICS.__getitem__, LOOKUP)
    assert [[f.spec for f in group] for group in resolved] == groups
    with pytest.raises(UnknownTopicError, match="/nothing/x"):
        resolve_groups([["/nothing/x"]], TOPICS, TOPICS.__getitem__, LOOKUP)


def test_dynamic_classes_from_a_bag_definition_resolve_and_extract() -> None:
    generated = genpy.dynamic.generate_dynamic("geometry_msgs/WrenchStamped", WrenchStamped._full_text)
    dynamic_class = generated["geometry_msgs/WrenchStamped"]
    target = resolve_field("/w", "wrench/torque/y", dynamic_class, generated.get)
    message = dynamic_class()
    message.wrench.torque.y = -2.5
    assert extract(message, target) == -2.5


# ---------------------------------------------------------------- extraction and time


def test_extract_nested_arrays_times_and_booleans() -> None:
    assert extract(_wrench(1.0, (1.0, -2.0, 30.0)), _resolve("/ur5/contact_force/wrench/force/z")) == 30.0
    assert extract(_joints(0.5, [0.1, 0.2, 0.3]), _resolve("/ur5/joint_states/position[2]")) == 0.3
    markers = MarkerArray(markers=[Marker(id=4), Marker(id=7)])
    markers.markers[1].pose.position.x = 1.25
    assert extract(markers, _resolve("/vis/markers[1]/pose/position/x")) == 1.25
    assert extract(markers, _resolve("/vis/markers[1]/id")) == 7.0
    assert extract(_wrench(12.25, (0, 0, 0)), _resolve("/ur5/contact_force/header/stamp")) == 12.25
    flag = resolve_field("/flag", "data", Bool, LOOKUP)
    assert extract(Bool(True), flag) == 1.0 and isinstance(extract(Bool(False), flag), float)


def test_extract_past_the_end_names_the_field() -> None:
    with pytest.raises(ExtractionError, match=r"/ur5/joint_states/position\[5\].*3 element"):
        extract(_joints(0.0, [0.0, 0.1, 0.2]), _resolve("/ur5/joint_states/position[5]"))


def test_message_time_is_the_stamp_else_the_receive_time() -> None:
    assert message_time(_wrench(3.5, (0, 0, 0)), received=9.0) == 3.5
    assert message_time(Pose(), received=9.0) == 9.0
    assert message_time(WrenchStamped(), received=4.25) == 4.25


# ---------------------------------------------------------------- recording, CSV, figure


def _recording() -> Recording:
    groups = resolve_groups(
        parse_arguments(
            [
                "/ur5/contact_force/wrench/force/x:z",
                "/ur5/joint_states/position[1]",
                "/ur5/contact_force/wrench/force/z",
            ]
        ),
        TOPICS,
        TOPICS.__getitem__,
        LOOKUP,
    )
    recording = Recording(groups, TOPICS)
    for k in range(5):
        recording.add("/ur5/joint_states", _joints(0.001 * (k + 1), [0.0, -1.0 + 0.1 * k]), received=99.0)
    recording.add("/ur5/contact_force", _wrench(0.0025, (1.0, 2.0, 30.0)), received=99.0)
    recording.add("/ur5/contact_force", _wrench(0.0005, (-1.0, 0.0, 29.0)), received=99.0)
    return recording


def test_recording_groups_fields_by_topic_and_sorts_by_time() -> None:
    recording = _recording()
    assert [f.spec for f in recording.fields] == [
        "/ur5/contact_force/wrench/force/x",
        "/ur5/contact_force/wrench/force/z",
        "/ur5/joint_states/position[1]",
    ]
    assert recording.counts() == {"/ur5/contact_force": 2, "/ur5/joint_states": 5}
    t, z = recording.data("/ur5/contact_force/wrench/force/z")
    np.testing.assert_array_equal(t, [0.0005, 0.0025])
    np.testing.assert_array_equal(z, [29.0, 30.0])
    assert recording.time_range() == (0.0005, 0.005)
    with pytest.raises(KeyError, match="nothing"):
        recording.data("nothing")


def test_csv_has_one_column_per_field_and_rows_in_time_order(tmp_path) -> None:
    path = _recording().write_csv(tmp_path / "out" / "data.csv")
    header, data = read_csv(path)
    assert header == [
        "time",
        "/ur5/contact_force/wrench/force/x",
        "/ur5/contact_force/wrench/force/z",
        "/ur5/joint_states/position[1]",
    ]
    assert data.shape == (7, 4)
    assert np.all(np.diff(data[:, 0]) >= 0)
    force_rows = data[~np.isnan(data[:, 2])]
    np.testing.assert_array_equal(force_rows, [[0.0005, -1.0, 29.0, np.nan], [0.0025, 1.0, 30.0, np.nan]])
    joint_rows = data[~np.isnan(data[:, 3])]
    np.testing.assert_allclose(joint_rows[:, 3], [-1.0, -0.9, -0.8, -0.7, -0.6])
    assert np.isnan(joint_rows[:, 1:3]).all()


def test_figure_has_one_subplot_per_argument_with_the_data(tmp_path) -> None:
    recording = _recording()
    view = TopicFigure(recording, title="test")
    path = view.save(tmp_path / "plot.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(view.axes) == 3
    lines = {spec: line for _ax, spec, line in view.lines}
    np.testing.assert_array_equal(lines["/ur5/contact_force/wrench/force/z"].get_ydata(), [29.0, 30.0])
    assert len(lines["/ur5/joint_states/position[1]"].get_xdata()) == 5
    assert "header.stamp" in view.axes[-1].get_xlabel()


def test_wall_clock_times_start_at_the_first_sample() -> None:
    groups = resolve_groups([["/ur5/ee_pose/position/z"]], TOPICS, TOPICS.__getitem__, LOOKUP)
    recording = Recording(groups, TOPICS)
    for k in range(3):
        recording.add("/ur5/ee_pose", Pose(), received=1.7e9 + k)
    view = TopicFigure(recording)
    view.update()
    np.testing.assert_array_equal(view.lines[0][2].get_xdata(), [0.0, 1.0, 2.0])
    assert "since the first sample" in view.axes[-1].get_xlabel()
    assert "receive time" in view.axes[-1].get_xlabel()
