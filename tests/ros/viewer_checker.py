#!/usr/bin/env python3
"""rostest node: the web viewer during a lab run, seen by headless Chromium (SwiftShader WebGL).

Screenshots of the live page: with everything shown, with the robot hidden
and with robot and table hidden (parts hidden through the server's ZeroMQ
API, as any meshcat client would). The robot must change the pixels where
the tool is (its projection by the page's own camera), and arm plus table
must fill most of the 800x600 view. Also: the server listens on
127.0.0.1 only, markers and trail are in the scene, bad ports give a clear
message and exit codes, and the lab finishes although a viewer failed.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
import unittest
import urllib.request
from pathlib import Path
from urllib.parse import urlparse

import numpy as np
import rospy
import rostest
from net_tools import LOOPBACK_HEX, listening
from PIL import Image

from viewer.meshcat_server import LOOPBACK
from viewer.web_viewer import ROOT, client, scene_paths_expression, scene_ready_expression

# rostest puts only this script's folder on sys.path; the test tools are in tests/tools.
sys.path.append(str(Path(__file__).resolve().parents[1] / "tools"))
from headless_browser import HeadlessBrowser
from ros_params import wait_for_param

#: Wall time allowed for the viewer to come up and for the page to load its scene, s.
WAIT = 240.0
WIDTH, HEIGHT = 800, 600
#: Path of the tool's link in the page's scene tree.
TOOL_NODE = ["l8", "robot", "wrist_3_link_0"]
TOOL_PIXELS_JS = (
    "(() => { const o = viewer.scene_tree.find(" + json.dumps(TOOL_NODE) + ").object;"
    " const p = new MeshCat.THREE.Vector3(); o.getWorldPosition(p); p.project(viewer.camera);"
    f" return [(p.x + 1) / 2 * {WIDTH}, (1 - p.y) / 2 * {HEIGHT}]; }})()"
)
TWO_FRAMES_JS = "new Promise(r => requestAnimationFrame(() => requestAnimationFrame(() => r(true))))"


def _visible_js(path: list[str], visible: bool) -> str:
    return f"viewer.scene_tree.find({json.dumps(path)}).object.visible === {str(visible).lower()}"


def _changed(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Mask of pixels that differ by more than a little (SwiftShader is deterministic, but stay tolerant)."""
    return np.abs(a.astype(int) - b.astype(int)).max(axis=2) > 24


def _bbox(mask: np.ndarray) -> tuple[int, int]:
    """(width, height) in pixels of the bounding box of a mask."""
    rows, cols = np.nonzero(mask)
    if rows.size == 0:
        return 0, 0
    return int(cols.max() - cols.min() + 1), int(rows.max() - rows.min() + 1)


def _run_viewer(port: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["rosrun", "robot_control", "web_viewer_node.py", "__name:=viewer_port_check", f"_viewer_port:={port}"],
        capture_output=True,
        text=True,
        timeout=WAIT,
        check=False,
    )


class ViewerLabTest(unittest.TestCase):
    url = ""
    zmq_url = ""
    mesh_count = 0
    shots: Path = Path()

    @classmethod
    def setUpClass(cls) -> None:
        rospy.init_node("viewer_checker", disable_rostime=True)
        cls.url = str(wait_for_param("/web_viewer/url", WAIT))
        cls.zmq_url = str(wait_for_param("/web_viewer/zmq_url", WAIT))
        cls.mesh_count = int(wait_for_param("/web_viewer/mesh_count", WAIT))
        cls.shots = Path(rospy.get_param("~screenshots"))

    def test_1_page_is_served_on_loopback_only(self) -> None:
        address = urlparse(self.url)
        self.assertEqual(address.hostname, LOOPBACK)
        with urllib.request.urlopen(self.url, timeout=10) as page:
            self.assertIn("MeshCat.Viewer", page.read().decode())
        self.assertEqual(listening(address.port), [LOOPBACK_HEX])
        zmq_port = int(self.zmq_url.rsplit(":", 1)[1])
        self.assertEqual(listening(zmq_port), [LOOPBACK_HEX])

    def _hide(self, vis: object, browser: HeadlessBrowser, parts: list[str], visible: bool) -> None:
        for part in parts:
            vis[f"{ROOT}/{part}"].set_property("visible", visible)
        for part in parts:
            browser.wait_for(_visible_js(["l8", *part.split("/")], visible), WAIT)
        browser.evaluate(TWO_FRAMES_JS)

    def _shot(self, browser: HeadlessBrowser, name: str) -> np.ndarray:
        path = browser.screenshot(self.shots / f"{name}.png")
        with Image.open(path) as image:
            return np.asarray(image.convert("RGB"))

    def test_2_chromium_shows_robot_markers_and_trail(self) -> None:
        connection = client(self.zmq_url)
        with HeadlessBrowser(WIDTH, HEIGHT) as browser:
            browser.goto(self.url)
            browser.wait_for(scene_ready_expression(self.mesh_count), WAIT)
            paths_js = scene_paths_expression()
            wanted = [
                f"{ROOT}/markers/target/0",
                f"{ROOT}/markers/reference/0",
                f"{ROOT}/markers/contact_force/0",
                f"{ROOT}/trail",
            ]
            browser.wait_for(
                f"(() => {{ const p = {paths_js}; return {json.dumps(wanted)}"
                ".every(w => p.some(x => x.startsWith(w))); })()",
                WAIT,
            )
            browser.evaluate(TWO_FRAMES_JS)
            full = self._shot(browser, "full")
            tool_x, tool_y = browser.evaluate(TOOL_PIXELS_JS)
            self._hide(connection, browser, ["robot"], False)
            no_robot = self._shot(browser, "no_robot")
            self._hide(connection, browser, ["world/table_top"], False)
            no_arm_no_table = self._shot(browser, "no_robot_no_table")
            self._hide(connection, browser, ["robot", "world/table_top"], True)
        connection.window.close()
        self.assertEqual(full.shape, (HEIGHT, WIDTH, 3))
        robot = _changed(full, no_robot)
        self.assertGreater(robot.mean(), 0.03, "hiding the robot changed almost nothing: is it drawn?")
        x, y = int(round(tool_x)), int(round(tool_y))
        self.assertTrue(0 <= x < WIDTH and 0 <= y < HEIGHT, f"tool projected outside the view at {x}, {y}")
        window = robot[max(y - 6, 0) : y + 7, max(x - 6, 0) : x + 7]
        self.assertGreater(window.mean(), 0.5, f"the pixels at the tool ({x}, {y}) do not show the robot")
        width, height = _bbox(_changed(full, no_arm_no_table))
        self.assertGreater(width, 0.55 * WIDTH, f"arm and table span {width} of {WIDTH} px")
        self.assertGreater(height, 0.65 * HEIGHT, f"arm and table span {height} of {HEIGHT} px")

    def test_3_bad_port_and_port_in_use_are_refused_clearly(self) -> None:
        bad = _run_viewer("99999")
        self.assertEqual(bad.returncode, 2, bad.stdout + bad.stderr)
        self.assertIn("viewer_port must be an integer in [0, 65535]", bad.stdout + bad.stderr)
        with socket.socket() as taken:
            taken.bind((LOOPBACK, 0))
            taken.listen(1)
            port = taken.getsockname()[1]
            busy = _run_viewer(str(port))
        self.assertEqual(busy.returncode, 1, busy.stdout + busy.stderr)
        self.assertIn(f"{LOOPBACK}:{port} cannot start: port in use", busy.stdout + busy.stderr)

    def test_4_lab_finishes_although_a_viewer_failed(self) -> None:
        summary = Path(rospy.get_param("~results_dir")) / "summary.json"
        deadline = time.monotonic() + 480.0
        while not summary.exists() and time.monotonic() < deadline:
            time.sleep(0.5)
        self.assertTrue(summary.exists(), "the lab wrote no summary")
        data = json.loads(summary.read_text())
        self.assertEqual(data["exercise"], "2.3")
        self.assertGreaterEqual(data["sim_time"], 8.0)


if __name__ == "__main__":
    rostest.rosrun("l8_tests", "viewer_lab", ViewerLabTest)
