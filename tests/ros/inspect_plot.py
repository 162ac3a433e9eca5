#!/usr/bin/env python3
"""rostest node: plot_topics on a running lab and on the bags of ``record:=true``, the way a student runs them.

Each lab run is ``roslaunch launch/L8_admittance.launch ... record:=true`` on a
master of its own (a free port), started from here, so that the bag is
closed by roslaunch itself (two runs: one ends by itself, one by Ctrl-C):

1. exercise 2.3 with a short push, ending by itself, at real time (``max_rtf:=1``:
   see _assert_same_samples). While it runs,
   ``plot_topics FORCE:xyz position[0] --output --csv`` records it live (stopped
   with SIGINT once the lab is over) and ``--duration 1`` ends after 1 s of
   simulated time. The live CSV holds the push force within 5 % during the push,
   zero before, increasing times and every joint state (1 ms apart). Then L8.bag
   is closed (no ``.active``) and holds every lab topic, and ``plot_topics --bag``
   gives the push force within 5 % and the same values as the live recording at
   the same stamps; a topic not in the bag exits 2 naming it.
2. exercise 2.5, stopped with Ctrl-C (SIGINT to roslaunch's process group, as a
   terminal does) once payload estimates are published. Before that, a missing
   topic and a non-numeric field exit 2 naming them (live). The bag is closed and
   also holds /ur5/payload_estimate.

The other bad fields are checked on bags written by tests/unit/test_topic_plot_cli.py.

Private parameters: ``workdir``, ``timeout`` (wall s per run).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import unittest
from pathlib import Path

import numpy as np
import rosbag
import rospy
import rostest

# rostest puts only this script's folder on sys.path; the test tools are in tests/tools.
sys.path.append(str(Path(__file__).resolve().parents[1] / "tools"))
from inspect_common import (
    FORCE_SPEC,
    JOINT_COLUMN,
    LAB_TOPICS,
    check_push_csv,
    plot_topics,
    start_plot_topics,
    workdir,
)
from ros_env import free_port

from topic_plot.core import read_csv

PUSH_FORCE = np.array([10.0, 0.0, -25.0])
PUSH_TIME, PUSH_DURATION, DURATION = 0.5, 1.5, 3.0
REPOSITORY = Path(__file__).resolve().parents[2]
#: Share of the live samples the bag must hold over their common span (see _assert_same_samples).
MIN_BAG_SHARE = 0.95


def lab_environment() -> dict:
    """The environment of a lab run on a master of its own (a free port on loopback)."""
    env = dict(os.environ)
    env["ROS_MASTER_URI"] = f"http://127.0.0.1:{free_port()}"  # ROS_HOME stays the suite's
    return env


def start_lab(results: Path, env: dict, *arguments: str) -> subprocess.Popen:
    """``roslaunch L8_admittance.launch record:=true`` in a new session (its own process group); log next to results."""
    results.parent.mkdir(parents=True, exist_ok=True)
    with (results.parent / f"{results.name}.log").open("w") as log:
        return subprocess.Popen(
            [
                "roslaunch",
                str(REPOSITORY / "launch" / "L8_admittance.launch"),
                "record:=true",
                f"results_dir:={results}",
                *arguments,
            ],
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )


class PlotAndRecordCheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        rospy.init_node("inspect_plot", anonymous=True)
        cls.folder = workdir(rospy.get_param("~workdir", ""), "inspect_plot")
        cls.timeout = float(rospy.get_param("~timeout", 300.0))

    def _closed_bag(self, results: Path, topics: tuple[str, ...]) -> rosbag.Bag:
        bag_path = results / "L8.bag"
        self.assertFalse((results / "L8.bag.active").exists(), "the bag was left .active (not closed)")
        self.assertTrue(bag_path.is_file(), f"no {bag_path}")
        bag = rosbag.Bag(str(bag_path))
        recorded = bag.get_type_and_topic_info().topics
        for topic in topics:
            self.assertIn(topic, recorded, f"{topic} is not in the bag")
            self.assertGreater(recorded[topic].message_count, 0, f"{topic}: no message in the bag")
        return bag

    def _assert_refused(self, spec: str, named: list[str], *source: str, env: dict | None = None) -> None:
        result = plot_topics(*source, spec, "--output", str(self.folder / "bad.png"), env=env)
        self.assertEqual(result.returncode, 2, f"{spec}: exit {result.returncode}\n{result.stderr}")
        for text in named:
            self.assertIn(text, result.stderr, f"{spec}: the error does not name '{text}'")
        self.assertFalse((self.folder / "bad.png").exists())

    def test_1_live_and_bag_of_a_lab_that_ends_by_itself(self) -> None:
        results = self.folder / "lab_2_3"
        env = lab_environment()
        lab = start_lab(
            results,
            env,
            "exercise:=2.3",
            f"duration:={DURATION}",
            f"push_time:={PUSH_TIME}",
            f"push_duration:={PUSH_DURATION}",
            f"push_force:=[{','.join(map(str, PUSH_FORCE))}]",
            "max_rtf:=1",
        )
        live_csv, short_csv = results / "live.csv", results / "short.csv"
        live = start_plot_topics(
            FORCE_SPEC,
            JOINT_COLUMN,
            "--wait",
            "90",
            "--output",
            str(results / "live.png"),
            "--csv",
            str(live_csv),
            env=env,
        )
        short = start_plot_topics(
            "/ur5/ee_pose/position/z",
            "--duration",
            "1",
            "--wait",
            "90",
            "--output",
            str(results / "short.png"),
            "--csv",
            str(short_csv),
            env=env,
        )
        self.assertEqual(lab.wait(timeout=self.timeout), 0, f"roslaunch failed, see {results}.log")
        live.send_signal(signal.SIGINT)
        out, err = live.communicate(timeout=30)
        self.assertEqual(live.returncode, 0, f"live plot_topics:\n{out}\n{err}")
        self.assertEqual((results / "live.png").read_bytes()[:4], b"\x89PNG")
        summary = json.loads((results / "summary.json").read_text())
        push_start = float(summary["exercise_start"]) + PUSH_TIME
        figures = check_push_csv(self, live_csv, PUSH_FORCE, push_start, PUSH_DURATION)
        self.assertAlmostEqual(figures["q0_last"], 0.5, delta=0.02)
        rospy.loginfo("inspect_plot live 2.3: %s", figures)

        out, err = short.communicate(timeout=30)
        self.assertEqual(short.returncode, 0, f"plot_topics --duration 1:\n{out}\n{err}")
        header, data = read_csv(short_csv)
        self.assertEqual(header, ["time", "/ur5/ee_pose/position/z"])
        span = data[-1, 0] - data[0, 0]
        self.assertTrue(0.8 < span <= 1.0 + 1e-9, f"--duration 1 recorded {span:.3f} s")
        self.assertTrue(np.all(np.diff(data[:, 0]) >= 0.0), "receive times go backwards")

        with self._closed_bag(results, LAB_TOPICS) as bag:
            joint_messages = bag.get_message_count("/ur5/joint_states")
        bag_csv = results / "bag.csv"
        result = plot_topics(
            "--bag",
            str(results / "L8.bag"),
            FORCE_SPEC,
            JOINT_COLUMN,
            "--output",
            str(results / "bag.png"),
            "--csv",
            str(bag_csv),
        )
        self.assertEqual(result.returncode, 0, result.stderr)
        self.assertEqual((results / "bag.png").read_bytes()[:4], b"\x89PNG")
        bag_figures = check_push_csv(self, bag_csv, PUSH_FORCE, push_start, PUSH_DURATION, lossless=False)
        self.assertEqual(bag_figures["joint_samples"], joint_messages)
        self._assert_same_samples(live_csv, bag_csv)
        rospy.loginfo("inspect_plot bag 2.3: %s", bag_figures)
        self._assert_refused(
            "/ur5/payload_estimate/data",
            ["/ur5/payload_estimate/data", "topics of L8.bag"],
            "--bag",
            str(results / "L8.bag"),
        )

    def _assert_same_samples(self, live_csv: Path, bag_csv: Path) -> None:
        """Where both have a sample (same stamp), live and bag hold the same value; the bag lacks few.

        The live recording has every sample (checked before). rosbag record
        connects to each publisher a moment after it appears (the bag may lack
        the first samples of a topic), and its subscriber queue holds 100
        messages: on a machine too busy to run it for 0.1 s of simulated time it
        drops some. Headless, 0.1 s of simulated time passes in 0.03 s of wall
        time, which a loaded machine can take from rosbag; at real time it is
        0.1 s (shorter only while the pacer catches up after a stall of the
        pair). Hence the run at real time and: over the common span, at least
        MIN_BAG_SHARE of the live samples are in the bag, and every bag sample
        is a live one.
        """
        live_header, live = read_csv(live_csv)
        bag_header, bag = read_csv(bag_csv)
        self.assertEqual(live_header, bag_header)
        for index in range(1, len(live_header)):
            name = live_header[index]
            live_rows = dict(live[~np.isnan(live[:, index])][:, [0, index]])
            bag_rows = bag[~np.isnan(bag[:, index])][:, [0, index]]
            start, end = max(min(live_rows), bag_rows[0, 0]), min(max(live_rows), bag_rows[-1, 0])
            common = bag_rows[(bag_rows[:, 0] >= start) & (bag_rows[:, 0] <= end)]
            live_count = sum(1 for t in live_rows if start <= t <= end)
            self.assertGreater(live_count, 100, f"{name}: live and bag hardly overlap")
            unknown = [t for t, _ in common if t not in live_rows]
            self.assertFalse(unknown, f"{name}: {len(unknown)} bag sample(s) with a stamp the live run never saw")
            np.testing.assert_array_equal(common[:, 1], [live_rows[t] for t in common[:, 0]], err_msg=name)
            self.assertGreaterEqual(
                len(common), MIN_BAG_SHARE * live_count, f"{name}: the bag has {len(common)} of {live_count} samples"
            )

    def test_2_bag_of_a_lab_stopped_with_ctrl_c(self) -> None:
        results = self.folder / "lab_2_5"
        env = lab_environment()
        lab = start_lab(results, env, "exercise:=2.5")
        try:
            # Estimates start after homing (~0.9 s) and the settling time (1 s): 2.5 s of simulated time sees some.
            live = plot_topics(
                "/ur5/payload_estimate/data",
                "--duration",
                "2.5",
                "--wait",
                "90",
                "--output",
                str(results / "payload_live.png"),
                "--csv",
                str(results / "live.csv"),
                env=env,
                timeout=self.timeout,
            )
            self.assertEqual(live.returncode, 0, live.stderr)
            self.assertGreater(len(read_csv(results / "live.csv")[1]), 10, "too few live payload estimates")
            self.assertTrue((results / "L8.bag.active").exists(), "no L8.bag.active while recording")
            self._assert_refused(
                "/ur5/contact_forse/wrench/force/x",
                ["/ur5/contact_forse/wrench/force/x", "did you mean /ur5/contact_force"],
                env=env,
            )
            self._assert_refused("/ur5/joint_states/name[0]", ["/ur5/joint_states/name[0]", "not a number"], env=env)
        finally:
            os.killpg(lab.pid, signal.SIGINT)
            code = lab.wait(timeout=self.timeout)
        self.assertEqual(code, 0, f"roslaunch after Ctrl-C: exit {code}, see {results}.log")
        with self._closed_bag(results, (*LAB_TOPICS, "/ur5/payload_estimate")) as bag:
            end = bag.get_end_time()
        csv_path = results / "payload.csv"
        result = plot_topics(
            "--bag",
            str(results / "L8.bag"),
            "/ur5/payload_estimate/data",
            "--output",
            str(results / "payload.png"),
            "--csv",
            str(csv_path),
        )
        self.assertEqual(result.returncode, 0, result.stderr)
        header, data = read_csv(csv_path)
        self.assertEqual(header, ["time", "/ur5/payload_estimate/data"])
        self.assertTrue(np.isfinite(data[:, 1]).all() and (data[:, 0] <= end + 1e-9).all())
        rospy.loginfo("inspect_plot 2.5: %d payload estimates up to %.3f s, last %.3f kg", len(data), end, data[-1, 1])


if __name__ == "__main__":
    rostest.rosrun("l8_tests", "inspect_plot", PlotAndRecordCheck)
