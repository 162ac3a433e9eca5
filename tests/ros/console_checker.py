#!/usr/bin/env python3
"""rostest node: the lab console of a running exercise 2.3 in headless Chromium.

The page must plot ``/ur5/contact_force/wrench/force/z`` (the 2.3 preset);
its "push" button, (0, 0, 20) N for 1 s, must make the plotted force step to
20 N within 0.1 s of simulated time after the push starts on the simulated
F/T sensor (``/ur5/wrench``), and the tool, computed with the Pinocchio
model from ``/ur5/joint_states``, must rise by F/K within 5 % (and follow the
admittance's first-order response). A field that does not exist gets, on the
page, the message plot_topics gives; requests from another origin (a forged
Origin or Host header, and a page served from another port in the browser)
are refused and push nothing. The other controls: pause and resume stop
and restart the simulated clock, "Arm to q0" and the payload are accepted,
a bad mass and a missing simulator are refused with their reason.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import threading
import time
import unittest
import urllib.error
import urllib.request
from functools import partial
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import urlparse

import numpy as np
import pinocchio as pin
import rospy
import rostest
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState

from base_controllers.params import base_offset, robot_params
from base_controllers.utils.robot_model import getRobotModel
from lab_exercises.L8_conf import lab_params
from viewer.console import ControlRequest
from viewer.console_ros import SimulatorControls

# rostest puts only this script's folder on sys.path; the test tools are in tests/tools.
sys.path.append(str(Path(__file__).resolve().parents[1] / "tools"))
from headless_browser import HeadlessBrowser
from ros_params import wait_for_param

WAIT = 300.0
FORCE_SPEC = "/ur5/contact_force/wrench/force/z"
PUSH = 20.0
PUSH_DURATION = 1.0
BAD_FIELD = "/ur5/contact_force/wrench/force/w"


class Recorder:
    """Stamped /ur5/wrench force z and /ur5/joint_states positions (simulated time), thread-safe."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.wrench: list[tuple[float, float]] = []
        self.states: list[tuple[float, np.ndarray]] = []
        rospy.Subscriber("/ur5/wrench", WrenchStamped, self._on_wrench, queue_size=None, tcp_nodelay=True)
        rospy.Subscriber("/ur5/joint_states", JointState, self._on_state, queue_size=None, tcp_nodelay=True)

    def _on_wrench(self, message: WrenchStamped) -> None:
        with self._lock:
            self.wrench.append((message.header.stamp.to_sec(), message.wrench.force.z))

    def _on_state(self, message: JointState) -> None:
        with self._lock:
            self.states.append((message.header.stamp.to_sec(), np.array(message.position)))

    def now(self) -> float:
        with self._lock:
            return self.states[-1][0] if self.states else 0.0

    def settled(self, quiet: float, timeout: float) -> float:
        """The latest stamp once no joint state has come for ``quiet`` s of wall time (those in flight are in)."""
        deadline = time.monotonic() + timeout
        while True:
            before = self.now()
            time.sleep(quiet)
            if self.now() == before:
                return before
            if time.monotonic() > deadline:
                raise AssertionError(f"simulated time still runs ({self.now():.3f} s) after {timeout} s")

    def wait_until(self, sim_time: float, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while self.now() < sim_time:
            if time.monotonic() > deadline:
                raise AssertionError(f"simulated time stayed at {self.now():.3f} s, below {sim_time:.3f} s")
            time.sleep(0.1)

    def force_z(self) -> np.ndarray:
        with self._lock:
            return np.array(self.wrench).reshape(-1, 2)


def _post(url: str, body: dict, headers: dict[str, str]) -> tuple[int, dict]:
    request = urllib.request.Request(
        url, data=json.dumps(body).encode(), method="POST", headers={"Content-Type": "application/json", **headers}
    )
    try:
        with urllib.request.urlopen(request, timeout=20) as answer:
            return answer.status, json.loads(answer.read())
    except urllib.error.HTTPError as error:
        return error.code, json.loads(error.read())


def _plot_topics_error(field: str) -> str:
    """What plot_topics says about ``field`` on this master (its error line, without the prefix)."""
    result = subprocess.run(
        ["rosrun", "robot_control", "plot_topics", field, "--duration", "0.1", "--output", "/dev/null"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert result.returncode == 2, result.stdout + result.stderr
    line = [x for x in result.stderr.splitlines() if x.startswith("plot_topics: error: ")][-1]
    return line[len("plot_topics: error: ") :]


class ConsoleLabTest(unittest.TestCase):
    url = ""
    browser: HeadlessBrowser
    recorder: Recorder

    @classmethod
    def setUpClass(cls) -> None:
        rospy.init_node("console_checker", disable_rostime=True)
        cls.recorder = Recorder()
        cls.url = str(wait_for_param("/web_viewer/console_url", WAIT))
        cls.browser = HeadlessBrowser(1280, 720)
        cls.browser.goto(cls.url)
        cls.browser.wait_for(
            f"window.l8console && l8console.state.groups.flat().includes({json.dumps(FORCE_SPEC)})"
            " && l8console.state.received > 20",
            WAIT,
        )

    @classmethod
    def tearDownClass(cls) -> None:
        cls.browser.close()

    def _series(self, spec: str) -> np.ndarray:
        data = self.browser.evaluate(
            f"(() => {{ const s = l8console.state.series.get({json.dumps(spec)}); return s ? [s.t, s.v] : null; }})()"
        )
        self.assertIsNotNone(data, f"the page does not plot {spec}")
        return np.array(data, dtype=float).T.reshape(-1, 2)

    def _tool_z(self, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
        """Times and world z of tool0 (m) over [t0, t1], from the joint states and the model."""
        robot = getRobotModel("ur5")
        tool = robot.model.getFrameId("tool0")
        data = robot.model.createData()
        with self.recorder._lock:
            states = [(t, q) for t, q in self.recorder.states if t0 <= t <= t1]
        z = []
        for _, q in states:
            pin.framesForwardKinematics(robot.model, data, q)
            z.append(base_offset("ur5")[2] + data.oMf[tool].translation[2])
        return np.array([t for t, _ in states]), np.array(z)

    def test_1_push_steps_the_plotted_force_and_moves_the_tool_by_f_over_k(self) -> None:
        # After the homing (0.86 s) and a settling second.
        self.recorder.wait_until(3.0, WAIT)
        self.browser.evaluate(
            "(() => { const set = (id, v) => { document.getElementById(id).value = v; };"
            f" set('fx', 0); set('fy', 0); set('fz', {PUSH}); set('push-duration', {PUSH_DURATION});"
            " document.getElementById('push').click(); return true; })()"
        )
        status = self.browser.wait_for(
            "(() => { const t = document.getElementById('control-status').textContent;"
            " return t.endsWith('...') ? '' : t; })()",
            WAIT,
        )
        self.assertIn("scheduled", status)
        self.assertNotIn("refused", status)
        deadline = time.monotonic() + WAIT
        while True:
            force = self.recorder.force_z()
            pushed = force[force[:, 1] > 0.5 * PUSH]
            if len(pushed) and self.recorder.now() > pushed[0, 0] + PUSH_DURATION + 1.0:
                break
            self.assertLess(time.monotonic(), deadline, "the push never reached the F/T sensor")
            time.sleep(0.2)
        onset = pushed[0, 0]
        span = pushed[-1, 0] - onset
        self.assertAlmostEqual(span, PUSH_DURATION, delta=0.01, msg="push length on /ur5/wrench")
        self.browser.wait_for(
            f"(() => {{ const s = l8console.state.series.get({json.dumps(FORCE_SPEC)});"
            f" return s.t.length && s.t[s.t.length - 1] > {onset + PUSH_DURATION + 0.5}; }})()",
            WAIT,
        )
        plotted = self._series(FORCE_SPEC)
        # Half a control period of margin: the chart's times (JSON floats of the stamps) and this node's
        # (rospy's to_sec) may round the same stamp a few ulp apart.
        before = plotted[(plotted[:, 0] > onset - 1.0) & (plotted[:, 0] < onset - 0.0005)]
        self.assertGreater(len(before), 10, "too few plotted samples before the push")
        self.assertLess(
            np.max(np.abs(before[:, 1])),
            0.5,
            f"plotted force before the push at {onset:.4f} s: {before[np.abs(before[:, 1]) >= 0.5][:5]}; "
            f"sensor around it: {force[(force[:, 0] > onset - 0.02) & (force[:, 0] < onset + 0.005)]}",
        )
        reached = plotted[(plotted[:, 0] >= onset) & (np.abs(plotted[:, 1] - PUSH) < 0.05 * PUSH)]
        self.assertTrue(len(reached), "the plotted force never reached 20 N")
        latency = reached[0, 0] - onset
        rospy.loginfo(f"console_checker: push-to-plot latency {1e3 * latency:.1f} ms of simulated time")
        print(f"push-to-plot latency: {1e3 * latency:.1f} ms of simulated time", flush=True)
        self.assertLessEqual(latency, 0.1)
        during = plotted[(plotted[:, 0] > onset + 0.1) & (plotted[:, 0] < onset + PUSH_DURATION - 0.02)]
        self.assertGreater(len(during), 20, "too few plotted samples during the push")
        np.testing.assert_allclose(during[:, 1], PUSH, atol=0.02 * PUSH)
        gaps = np.diff(plotted[(plotted[:, 0] > onset - 1.0) & (plotted[:, 0] < onset + 1.5), 0])
        # The console's subscriber queue drops what it cannot keep up with (a live chart does not lag):
        # a gap of a few decimation periods on a busy machine, never the stream.
        self.assertLess(np.max(gaps), 0.5, "plotted samples more than 0.5 s apart")
        self.assertGreater(np.min(gaps), 1.0 / 60.0 - 1e-6, "more than 60 samples a second plotted")
        # The tool, from the joint states and the model: K x + D x' = F, x(t) = F/K (1 - exp(-K t / D)).
        stiffness, damping = lab_params["Kx"][2, 2], lab_params["Dx"][2, 2]
        times, z = self._tool_z(onset - 0.5, onset + PUSH_DURATION + 0.3)
        z0 = np.mean(z[times < onset])
        rise = np.max(z) - z0
        print(f"tool rise {1e3 * rise:.2f} mm for F/K = {1e3 * PUSH / stiffness:.2f} mm", flush=True)
        self.assertAlmostEqual(rise / (PUSH / stiffness), 1.0, delta=0.05)
        during_push = (times >= onset) & (times <= onset + PUSH_DURATION)
        theory = PUSH / stiffness * (1.0 - np.exp(-stiffness * (times[during_push] - onset) / damping))
        np.testing.assert_allclose(z[during_push] - z0, theory, atol=0.05 * PUSH / stiffness)
        self.browser.screenshot(Path(rospy.get_param("~screenshot")))

    def test_2a_pause_freezes_the_charts_and_csv_exports_what_they_show(self) -> None:
        self.browser.evaluate("document.getElementById('pause-chart').click(); true")
        self.browser.wait_for("document.getElementById('pause-chart').textContent === 'Resume chart'", WAIT)
        time.sleep(0.5)  # a frame drawn before the pause
        draws = self.browser.evaluate("l8console.state.draws")
        shown_before = self.browser.evaluate("JSON.stringify(l8console.shown())")
        time.sleep(1.5)
        self.assertEqual(self.browser.evaluate("l8console.state.draws"), draws, "the charts redrew while paused")
        self.assertEqual(self.browser.evaluate("JSON.stringify(l8console.shown())"), shown_before)
        csv_lines = self.browser.evaluate("l8console.csv()").strip().splitlines()
        self.assertEqual(self.browser.evaluate("document.getElementById('pause-chart').textContent"), "Resume chart")
        self.browser.evaluate("document.getElementById('pause-chart').click(); true")
        self.browser.wait_for(f"l8console.state.draws > {draws}", WAIT)
        header = csv_lines[0].split(",")
        self.assertEqual(header, ["time", FORCE_SPEC, "/ur5/ee_pose/position/z", "/ur5/ee_pose_des/position/z"])
        shown = json.loads(shown_before)
        rows = [line.split(",") for line in csv_lines[1:]]
        times = [float(row[0]) for row in rows]
        self.assertEqual(times, sorted(times))
        force = [(float(row[0]), float(row[1])) for row in rows if row[1]]
        self.assertEqual(force, list(zip(shown[FORCE_SPEC]["t"], shown[FORCE_SPEC]["v"])))
        window = float(self.browser.evaluate("document.getElementById('window').value"))
        self.assertLessEqual(times[-1] - times[0], window + 1e-9, "the CSV holds more than the window shows")

    def test_2b_bad_field_shows_plot_topics_error(self) -> None:
        expected = _plot_topics_error(BAD_FIELD)
        self.browser.evaluate(
            f"(() => {{ document.getElementById('fields').value = {json.dumps(BAD_FIELD)};"
            " document.getElementById('plot').click(); return true; })()"
        )
        shown = self.browser.wait_for("document.getElementById('plot-error').textContent", WAIT)
        self.assertEqual(shown, expected)
        self.assertIn("does not exist", shown)
        # The charts keep the fields they had.
        self.assertTrue(self.browser.evaluate(f"l8console.state.groups.flat().includes({json.dumps(FORCE_SPEC)})"))
        self.browser.evaluate(
            "(() => { document.getElementById('fields').value = '/ur5/joint_states/position';"
            " document.getElementById('plot').click(); return true; })()"
        )
        shown = self.browser.wait_for(
            "(() => { const t = document.getElementById('plot-error').textContent;"
            " return t.includes('/ur5/joint_states/position') ? t : ''; })()",
            WAIT,
        )
        self.assertIn("is an array (float64[]), not a number", shown)

    def _click(self, button: str, **values: object) -> str:
        """Set inputs, click a control, and return the status line once the answer is in."""
        sets = "".join(
            f"document.getElementById({json.dumps(k.replace('_', '-'))}).value = {json.dumps(v)};"
            for k, v in values.items()
        )
        self.browser.evaluate(
            f"(() => {{ {sets} document.getElementById('control-status').textContent = '';"
            f" document.getElementById({json.dumps(button)}).click(); return true; }})()"
        )
        return self.browser.wait_for(
            "(() => { const t = document.getElementById('control-status').textContent;"
            " return t.endsWith('...') ? '' : t; })()",
            WAIT,
        )

    def test_3_controls_pause_resume_home_payload_and_refusals(self) -> None:
        self.assertIn("physics paused", self._click("pause-physics"))
        paused_at = self.recorder.settled(0.5, WAIT)  # states published before the pause may still be on their way
        time.sleep(1.0)
        self.assertAlmostEqual(self.recorder.now(), paused_at, delta=0.002, msg="the clock ran while paused")
        self.assertEqual(self._click("resume-physics"), "physics running")
        self.recorder.wait_until(paused_at + 0.5, WAIT)
        self.assertIn("arm put at q0", self._click("home"))
        refused = self._click("payload", mass="-1")
        self.assertIn("refused: payload mass must be in [0, 20] kg, got -1", refused)
        self.assertEqual(self.browser.evaluate("document.getElementById('control-status').className"), "refused")
        self.assertEqual(self._click("payload", mass="0.5"), "payload mass 0.5 kg")
        self.assertEqual(self._click("payload", mass="0"), "payload mass 0.0 kg")
        ok, message = SimulatorControls("ur5", services="/no_simulator").run(ControlRequest("pause"))
        self.assertFalse(ok)
        self.assertIn("no simulator offers /no_simulator/pause_physics", message)
        q0 = robot_params["ur5"]["q_0"]
        with self.recorder._lock:
            q_now = self.recorder.states[-1][1]
        np.testing.assert_allclose(q_now, q0, atol=0.02)

    def test_4_requests_from_another_origin_are_refused(self) -> None:
        address = urlparse(self.url)
        own = f"{address.hostname}:{address.port}"
        api = f"http://{own}/console/api/control"
        push = {"action": "push", "force": [0.0, 0.0, 50.0], "duration": 1.0}
        started = self.recorder.now()
        for headers in (
            {"Origin": "http://evil.example"},
            {},
            {"Host": f"evil.example:{address.port}", "Origin": f"http://evil.example:{address.port}"},
        ):
            status, answer = _post(api, push, headers)
            self.assertEqual(status, 403, (headers, answer))
            self.assertIn("refused", answer["message"])
        self.assertIn("another origin", _post(api, push, {"Origin": "http://evil.example"})[1]["message"])
        status, answer = _post(api, {"action": "pause"}, {"Origin": f"http://{own}"})
        self.assertEqual(status, 200)
        _post(api, {"action": "resume"}, {"Origin": f"http://{own}"})
        # A page of another origin (another port) in the browser: a simple POST and a websocket.
        with socket.socket() as probe:
            probe.bind(("127.0.0.1", 0))
            port = probe.getsockname()[1]
        server = ThreadingHTTPServer(("127.0.0.1", port), partial(SimpleHTTPRequestHandler, directory="/nonexistent"))
        thread = threading.Thread(target=server.serve_forever, daemon=True)
        thread.start()
        try:
            self.browser.goto(f"http://127.0.0.1:{port}/")
            self.browser.wait_for("document.readyState === 'complete'", WAIT)
            verdict = self.browser.evaluate(
                "(async () => { await fetch(" + json.dumps(api) + ", {method: 'POST', mode: 'no-cors',"
                " headers: {'Content-Type': 'text/plain'}, body: " + json.dumps(json.dumps(push)) + "});"
                " let cors = 'sent'; try { await fetch(" + json.dumps(api) + ", {method: 'POST',"
                " headers: {'Content-Type': 'application/json'}, body: " + json.dumps(json.dumps(push)) + "}); }"
                " catch (e) { cors = 'blocked'; }"
                " const ws = await new Promise(r => { const s = new WebSocket('ws://" + own + "/console/ws');"
                " s.onopen = () => r('open'); s.onerror = () => r('refused'); });"
                " return [cors, ws]; })()"
            )
        finally:
            server.shutdown()
            server.server_close()
        self.assertEqual(verdict, ["blocked", "refused"])
        self.recorder.wait_until(self.recorder.now() + 1.0, WAIT)
        force = self.recorder.force_z()
        after = force[force[:, 0] > started]
        self.assertGreater(len(after), 500)
        self.assertLess(np.max(np.abs(after[:, 1])), 1.0, "a refused request pushed the arm")


if __name__ == "__main__":
    rostest.rosrun("l8_tests", "console_lab", ConsoleLabTest)
