"""plot_topics' command line on bags written here (no master): data, exit status and messages of the errors."""

from __future__ import annotations

import importlib.machinery
import importlib.util
from pathlib import Path

import genpy
import numpy as np
import pytest
import rosbag
from geometry_msgs.msg import Pose, WrenchStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Header

from topic_plot.core import read_csv

SCRIPT = Path(__file__).resolve().parents[2] / "robot_control" / "scripts" / "plot_topics"
#: 2 s of a fake lab: joint states at 100 Hz, contact force at 50 Hz (a 30 N push from 0.5 s to 1.5 s),
#: tool pose at 10 Hz (no header: the record time is its time), payload estimate at 10 Hz.
DURATION = 2.0


def _load_cli():
    loader = importlib.machinery.SourceFileLoader("plot_topics_cli", str(SCRIPT))
    spec = importlib.util.spec_from_loader(loader.name, loader)
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    return module


CLI = _load_cli()


def _push(t: float) -> float:
    return 30.0 if 0.5 <= t < 1.5 else 0.0


@pytest.fixture(scope="module")
def bag_path(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("bag") / "L8.bag"
    with rosbag.Bag(str(path), "w") as bag:
        for k in range(1, int(DURATION * 100) + 1):
            t = 0.01 * k
            stamp = genpy.Time.from_sec(t)
            joints = JointState(
                header=Header(stamp=stamp), name=[f"j{i}" for i in range(6)], position=[0.5 + 0.1 * t] + [0.0] * 5
            )
            bag.write("/ur5/joint_states", joints, t=stamp)
            if k % 2 == 0:
                force = WrenchStamped(header=Header(stamp=stamp, frame_id="world"))
                force.wrench.force.z = _push(t)
                bag.write("/ur5/contact_force", force, t=stamp)
            if k % 10 == 0:
                pose = Pose()
                pose.position.z = 1.0 - 0.01 * t
                bag.write("/ur5/ee_pose", pose, t=genpy.Time.from_sec(t + 0.0005))
                bag.write("/ur5/payload_estimate", Float64(1.5), t=stamp)
    return path


def _run(capsys, *arguments: str) -> tuple[int, str, str]:
    code = CLI.main(list(arguments))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_bag_to_png_and_csv(bag_path: Path, tmp_path: Path, capsys) -> None:
    png, csv_path = tmp_path / "force.png", tmp_path / "force.csv"
    code, out, err = _run(
        capsys,
        "--bag",
        str(bag_path),
        "/ur5/contact_force/wrench/force/x:y:z",
        "/ur5/joint_states/position[0],/ur5/ee_pose/position/z",
        "--output",
        str(png),
        "--csv",
        str(csv_path),
    )
    assert code == 0, err
    assert str(png) in out and str(csv_path) in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    header, data = read_csv(csv_path)
    assert header == [
        "time",
        "/ur5/contact_force/wrench/force/x",
        "/ur5/contact_force/wrench/force/y",
        "/ur5/contact_force/wrench/force/z",
        "/ur5/joint_states/position[0]",
        "/ur5/ee_pose/position/z",
    ]
    force = data[~np.isnan(data[:, 3])]
    assert len(force) == 100
    np.testing.assert_array_equal(force[:, 3], [_push(t) for t in force[:, 0]])
    joints = data[~np.isnan(data[:, 4])]
    np.testing.assert_allclose(joints[:, 0], 0.01 * np.arange(1, 201))
    np.testing.assert_allclose(joints[:, 4], 0.5 + 0.1 * joints[:, 0])
    pose = data[~np.isnan(data[:, 5])]
    np.testing.assert_allclose(pose[:, 0], 0.1 * np.arange(1, 21) + 0.0005)
    assert np.all(np.diff(data[:, 0]) >= 0)


def test_bag_duration_keeps_the_first_seconds(bag_path: Path, tmp_path: Path, capsys) -> None:
    code, _out, err = _run(
        capsys,
        "--bag",
        str(bag_path),
        "/ur5/payload_estimate/data",
        "--duration",
        "0.5",
        "--output",
        str(tmp_path / "p.png"),
        "--csv",
        str(tmp_path / "p.csv"),
    )
    assert code == 0, err
    _header, data = read_csv(tmp_path / "p.csv")
    np.testing.assert_allclose(data[:, 0], [0.1, 0.2, 0.3, 0.4, 0.5])
    np.testing.assert_array_equal(data[:, 1], 1.5)


def test_headless_default_output_is_a_png_in_the_current_folder(
    bag_path: Path, tmp_path: Path, capsys, monkeypatch
) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    code, out, err = _run(capsys, "--bag", str(bag_path), "/ur5/joint_states/position[0]")
    assert code == 0, err
    written = list(tmp_path.glob("plot_topics_*.png"))
    assert len(written) == 1 and written[0].name in out


@pytest.mark.parametrize(
    ("field", "named"),
    [
        (
            "/ur5/contact_forse/wrench/force/x",
            ["/ur5/contact_forse/wrench/force/x", "topics of L8.bag", "did you mean /ur5/contact_force"],
        ),
        ("/ur5/contact_force/wrench/forse/x", ["forse", "geometry_msgs/Wrench", "force, torque"]),
        ("/ur5/contact_force/header/frame_id", ["/ur5/contact_force/header/frame_id", "string, not a number"]),
        ("/ur5/joint_states/position", ["/ur5/joint_states/position", "array", "position[0]"]),
        ("/ur5/ee_pose/position", ["geometry_msgs/Point", "/ur5/ee_pose/position/x"]),
        ("/ur5/ee_pose/position[0]", ["not an array"]),
        ("/ur5/payload_estimate", ["std_msgs/Float64", "/ur5/payload_estimate/data"]),
        ("/ur5/joint_states/position[0]:", ["position[0]:"]),
    ],
)
def test_bad_fields_exit_2_naming_them(bag_path: Path, tmp_path: Path, capsys, field: str, named: list[str]) -> None:
    code, out, err = _run(capsys, "--bag", str(bag_path), field, "--output", str(tmp_path / "bad.png"))
    assert code == 2
    assert out == ""
    assert err.startswith("plot_topics: error:")
    for text in named:
        assert text in err
    assert not (tmp_path / "bad.png").exists()


def test_array_element_past_the_end_exits_1(bag_path: Path, tmp_path: Path, capsys) -> None:
    code, _out, err = _run(
        capsys, "--bag", str(bag_path), "/ur5/joint_states/position[6]", "--output", str(tmp_path / "x.png")
    )
    assert code == 1
    assert "/ur5/joint_states/position[6]" in err and "6 element" in err


def test_missing_unclosed_and_broken_bags_exit_2(tmp_path: Path, capsys) -> None:
    code, _out, err = _run(capsys, "--bag", str(tmp_path / "none.bag"), "/a/x")
    assert code == 2 and "none.bag" in err
    (tmp_path / "rec.bag.active").write_bytes(b"#ROSBAG V2.0\n")
    code, _out, err = _run(capsys, "--bag", str(tmp_path / "rec.bag"), "/a/x")
    assert code == 2 and "rec.bag.active" in err and "not closed" in err
    (tmp_path / "junk.bag").write_bytes(b"not a bag")
    code, _out, err = _run(capsys, "--bag", str(tmp_path / "junk.bag"), "/a/x")
    assert code == 2 and "junk.bag" in err


def test_no_master_exits_2_naming_it(tmp_path: Path, capsys, monkeypatch) -> None:
    monkeypatch.setenv("ROS_MASTER_URI", "http://127.0.0.1:9")
    code, _out, err = _run(capsys, "/ur5/joint_states/position[0]", "--output", str(tmp_path / "x.png"))
    assert code == 2 and "no ROS master at http://127.0.0.1:9" in err


def test_a_live_recording_spans_at_most_the_duration_on_the_plot_axis() -> None:
    """A clock that lags behind the stamps (a fast simulation): messages stamped past the duration end it."""
    import threading

    source = object.__new__(CLI.LiveSource)  # the window alone: no master, no subscribers
    source.duration, source._first, source._window_passed, source._lock = 1.0, None, False, threading.Lock()
    stamps = [10.0 + 0.01 * k for k in range(150)]  # 1.5 s of stamps, whatever this node's clock says
    recorded = [t for t in stamps if not source._past_window(t)]
    assert recorded[0] == 10.0 and recorded[-1] - recorded[0] <= 1.0 + 1e-9
    assert recorded[-1] - recorded[0] > 0.98
    assert source._window_passed and source._past_window(10.5)  # nothing recorded after the window passed
